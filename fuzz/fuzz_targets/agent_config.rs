//! The agent config loader: TOML text to a validated `AgentConfig`, then
//! the controller it describes (what `flockmesh-agent run FILE` does before
//! it opens a session). Neither may panic, whatever the text; an error must
//! format (it is what the operator reads).

#![no_main]

use flockmesh_agent::config::AgentConfig;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match AgentConfig::from_toml(text) {
        Ok(config) => {
            if let Err(e) = config.controller() {
                let _ = e.to_string();
            }
        }
        Err(e) => {
            let _ = e.to_string();
        }
    }
});
