//! The outside tools some tests need (Python's Zenoh, openssl): each check
//! skips the test with how to get the tool, which under `CI=true` fails.

use crate::skip;

/// True (after [`skip`]) when `python3` cannot import `zenoh`, which the
/// Python clients' tests need (`pip install eclipse-zenoh`; CI installs it).
pub fn python_zenoh_missing(test: &str) -> bool {
    let ok = std::process::Command::new("python3")
        .args(["-c", "import zenoh"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        skip(
            test,
            "python3 has no zenoh module; pip install eclipse-zenoh",
        );
    }
    !ok
}

/// True (after [`skip`]) when `openssl`, which
/// `deploy/security/make-certs.sh` needs, is missing.
pub fn openssl_missing(test: &str) -> bool {
    let ok = std::process::Command::new("openssl")
        .arg("version")
        .output()
        .is_ok();
    if !ok {
        skip(test, "needs openssl for deploy/security/make-certs.sh");
    }
    !ok
}

/// True (after [`skip`]) when `python3` cannot import every module of
/// `modules`; `pip` is what to install (CI installs it).
pub fn python_modules_missing(test: &str, modules: &[&str], pip: &str) -> bool {
    let script = modules
        .iter()
        .map(|m| format!("import {m}"))
        .collect::<Vec<_>>()
        .join("; ");
    let ok = std::process::Command::new("python3")
        .args(["-c", &script])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        skip(
            test,
            &format!(
                "python3 cannot import {}; pip install {pip}",
                modules.join(", ")
            ),
        );
    }
    !ok
}

/// The Python modules `tests/python/read_mcap.py` needs, and their pip names.
pub const MCAP_MODULES: (&[&str], &str) =
    (&["mcap", "mcap_protobuf"], "mcap mcap-protobuf-support");

/// `tests/python/read_mcap.py MODE FILE` (the independent MCAP reader):
/// its JSON report.
pub fn read_mcap(mode: &str, file: &std::path::Path) -> anyhow::Result<serde_json::Value> {
    let script = crate::workspace_root().join("tests/python/read_mcap.py");
    let out = std::process::Command::new("python3")
        .arg(&script)
        .arg(mode)
        .arg(file)
        .output()
        .map_err(|e| anyhow::anyhow!("running python3: {e}"))?;
    anyhow::ensure!(
        out.status.success(),
        "read_mcap.py {mode} {} failed: {}",
        file.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    Ok(serde_json::from_slice(&out.stdout)?)
}
