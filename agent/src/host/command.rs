//! The host's control protocol on stdin and stdout, one line each way
//! (pure: parsing and formatting only).
//!
//! In: `kill ID`, `pause ID`, `resume ID`, `restart ID` (blank lines are
//! ignored). Out, once the command is carried out: `ok <verb> <ID>` or
//! `error <verb> <ID>: <why>`; and, unasked, `exited <ID>: <why>` when an
//! agent ends on its own (a fatal error). Logs go to stderr, never here.

use std::fmt;

/// What to do to one hosted agent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verb {
    /// Abort its task at once: no final Stop (SIGKILL).
    Kill,
    /// It stops doing anything; its tokens go after the lease (SIGSTOP).
    Pause,
    /// It continues (SIGCONT).
    Resume,
    /// Stop it gently, then start it again from its config file.
    Restart,
}

impl Verb {
    /// The word on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            Verb::Kill => "kill",
            Verb::Pause => "pause",
            Verb::Resume => "resume",
            Verb::Restart => "restart",
        }
    }
}

/// One command line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Command {
    /// What to do.
    pub verb: Verb,
    /// To whom.
    pub id: String,
}

impl fmt::Display for Command {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {}", self.verb.as_str(), self.id)
    }
}

/// A line that is not a command: the reply to give (`error ...`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BadLine(pub String);

/// Parses one stdin line; `Ok(None)` for a blank one.
pub fn parse(line: &str) -> Result<Option<Command>, BadLine> {
    let mut words = line.split_whitespace();
    let Some(word) = words.next() else {
        return Ok(None);
    };
    let rest: Vec<&str> = words.collect();
    let verb = match word {
        "kill" => Verb::Kill,
        "pause" => Verb::Pause,
        "resume" => Verb::Resume,
        "restart" => Verb::Restart,
        _ => {
            return Err(BadLine(format!(
                "error {word} {}: unknown command (kill, pause, resume, restart)",
                rest.join(" ")
            )))
        }
    };
    match rest.as_slice() {
        [id] => Ok(Some(Command {
            verb,
            id: (*id).to_string(),
        })),
        _ => Err(BadLine(format!(
            "error {word} {}: expected exactly one agent id",
            rest.join(" ")
        ))),
    }
}

/// The reply line to `command`.
pub fn reply(command: &Command, result: &Result<(), String>) -> String {
    match result {
        Ok(()) => format!("ok {command}"),
        Err(why) => format!("error {command}: {}", why.replace('\n', " ")),
    }
}

/// A line the host prints, read back (by the launcher).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Reply {
    /// `ok <verb> <ID>`.
    Ok(String),
    /// `error <verb> <ID>: <why>` (the whole line after `error `).
    Error(String),
    /// `exited <ID>: <why>`.
    Exited(String, String),
}

/// Reads one line the host printed; `None` for anything else.
pub fn parse_reply(line: &str) -> Option<Reply> {
    if let Some(rest) = line.strip_prefix("ok ") {
        return Some(Reply::Ok(rest.trim().to_string()));
    }
    if let Some(rest) = line.strip_prefix("error ") {
        return Some(Reply::Error(rest.trim().to_string()));
    }
    let rest = line.strip_prefix("exited ")?;
    let (id, why) = rest.split_once(": ").unwrap_or((rest, ""));
    Some(Reply::Exited(id.trim().to_string(), why.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(verb: Verb, id: &str) -> Command {
        Command {
            verb,
            id: id.into(),
        }
    }

    #[test]
    fn the_four_commands_parse() {
        assert_eq!(parse("kill uav1"), Ok(Some(cmd(Verb::Kill, "uav1"))));
        assert_eq!(parse("pause ugv2\n"), Ok(Some(cmd(Verb::Pause, "ugv2"))));
        assert_eq!(parse("  resume  x "), Ok(Some(cmd(Verb::Resume, "x"))));
        assert_eq!(parse("restart a-b"), Ok(Some(cmd(Verb::Restart, "a-b"))));
        assert_eq!(parse(""), Ok(None));
        assert_eq!(parse("   \n"), Ok(None));
    }

    #[test]
    fn bad_lines_get_an_error_reply() {
        let e = parse("fly uav1").unwrap_err().0;
        assert!(e.starts_with("error fly uav1: unknown command"), "{e}");
        let e = parse("kill").unwrap_err().0;
        assert!(e.starts_with("error kill : expected exactly one"), "{e}");
        let e = parse("kill a b").unwrap_err().0;
        assert!(e.starts_with("error kill a b: expected"), "{e}");
        assert!(parse("KILL a").is_err());
    }

    #[test]
    fn replies_round_trip() {
        let c = cmd(Verb::Kill, "uav3");
        assert_eq!(reply(&c, &Ok(())), "ok kill uav3");
        assert_eq!(
            reply(&c, &Err("not running\nat all".into())),
            "error kill uav3: not running at all"
        );
        assert_eq!(
            parse_reply("ok kill uav3"),
            Some(Reply::Ok("kill uav3".into()))
        );
        assert_eq!(
            parse_reply("error kill uav3: not running"),
            Some(Reply::Error("kill uav3: not running".into()))
        );
        assert_eq!(
            parse_reply("exited uav2: the agent failed: boom"),
            Some(Reply::Exited(
                "uav2".into(),
                "the agent failed: boom".into()
            ))
        );
        assert_eq!(parse_reply("2026-01-01 INFO something"), None);
    }
}
