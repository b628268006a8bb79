//! The scenario loader: TOML text to a validated `Scenario`, the path
//! `flockmesh-simbridge validate` takes (it then prints the name, the agent
//! count and the ticks). It may not panic, whatever the text; an error must
//! format (it is what the operator reads).

#![no_main]

use flockmesh_simbridge::scenario::Scenario;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match Scenario::from_toml_str(text, "<fuzz>") {
        Ok(s) => {
            let _ = format!("{} {} {}", s.name(), s.agents().len(), s.ticks());
        }
        Err(e) => {
            let _ = e.to_string();
        }
    }
});
