//! The key space: `<prefix>/<system>/<variable>` for values, `<prefix>/<system>/@cmd/<host>` for
//! a host's operator commands.
//!
//! The command key's `@cmd` chunk is a Zenoh verbatim chunk: wildcards never match it, so
//! `multicon/demo/**` is every variable of system `demo` and no command.

pub const DEFAULT_PREFIX: &str = "multicon";
/// The verbatim chunk under which hosts answer operator commands.
pub const COMMAND_CHUNK: &str = "@cmd";

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeySpace {
    prefix: String,
    system: String,
}

impl KeySpace {
    /// `prefix` and `system` must have passed [`check_prefix`] and [`check_chunk`].
    pub fn new(prefix: impl Into<String>, system: impl Into<String>) -> KeySpace {
        KeySpace { prefix: prefix.into(), system: system.into() }
    }

    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    pub fn system(&self) -> &str {
        &self.system
    }

    /// The key of a pool variable (variable names are valid key chunks once checked with
    /// [`check_variable`]).
    pub fn variable(&self, name: &str) -> String {
        format!("{}/{}/{name}", self.prefix, self.system)
    }

    /// Every variable of this system.
    pub fn all_variables(&self) -> String {
        format!("{}/{}/**", self.prefix, self.system)
    }

    /// Where host `host` answers commands.
    pub fn commands(&self, host: &str) -> String {
        format!("{}/{}/{COMMAND_CHUNK}/{host}", self.prefix, self.system)
    }
}

/// The command keys of every matching host: `None` matches any system or host.
pub fn command_selector(prefix: &str, system: Option<&str>, host: Option<&str>) -> String {
    format!("{prefix}/{}/{COMMAND_CHUNK}/{}", system.unwrap_or("*"), host.unwrap_or("*"))
}

/// One key chunk: not empty, no '/', no wildcard or reserved character, not verbatim ('@').
pub fn check_chunk(chunk: &str) -> Result<(), String> {
    if chunk.is_empty() {
        return Err("an empty name cannot be a key chunk".into());
    }
    if chunk.contains('/') {
        return Err(format!("'{chunk}' must not contain '/'"));
    }
    check_chunks(chunk)
}

/// A prefix: one or more chunks, e.g. "multicon" or "plant7/multicon".
pub fn check_prefix(prefix: &str) -> Result<(), String> {
    check_chunks(prefix)
}

/// A variable name as a key suffix: chunks separated by '/'.
pub fn check_variable(name: &str) -> Result<(), String> {
    check_chunks(name).map_err(|e| format!("variable '{name}' cannot be a Zenoh key: {e}"))
}

fn check_chunks(text: &str) -> Result<(), String> {
    for chunk in text.split('/') {
        if chunk.is_empty() {
            return Err(format!("'{text}' has an empty chunk (a leading, trailing or double '/')"));
        }
        if let Some(c) = chunk.chars().find(|c| matches!(c, '*' | '$' | '?' | '#')) {
            return Err(format!("'{text}' contains '{c}', which Zenoh reserves for wildcards"));
        }
        if chunk.starts_with('@') {
            return Err(format!("'{text}' has a chunk starting with '@', which Zenoh reserves"));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use zenoh::key_expr::KeyExpr;

    #[test]
    fn keys_are_prefix_system_variable() {
        let keys = KeySpace::new("multicon", "demo");
        assert_eq!(keys.variable("y"), "multicon/demo/y");
        assert_eq!(keys.variable("plant/tc.1"), "multicon/demo/plant/tc.1");
        assert_eq!(keys.commands("ctl"), "multicon/demo/@cmd/ctl");
        assert_eq!(command_selector("multicon", None, Some("ctl")), "multicon/*/@cmd/ctl");
        for key in [keys.variable("main.mode"), keys.all_variables(), keys.commands("ctl")] {
            KeyExpr::try_from(key.as_str()).unwrap_or_else(|e| panic!("{key}: {e}"));
        }
    }

    #[test]
    fn wildcards_over_variables_never_reach_commands() {
        let keys = KeySpace::new("multicon", "demo");
        let all = KeyExpr::try_from(keys.all_variables()).unwrap();
        let cmd = KeyExpr::try_from(keys.commands("ctl")).unwrap();
        let y = KeyExpr::try_from(keys.variable("y")).unwrap();
        assert!(all.intersects(&y));
        assert!(!all.intersects(&cmd), "** must not match the verbatim @cmd chunk");
        let any_host = KeyExpr::try_from(command_selector("multicon", None, None)).unwrap();
        assert!(any_host.intersects(&cmd));
    }

    #[test]
    fn names_that_are_not_keys_are_refused() {
        for bad in ["", "a//b", "/a", "a/", "a*", "$x", "@cmd", "x/@y", "a?b", "a#b"] {
            assert!(check_prefix(bad).is_err(), "{bad:?}");
        }
        assert!(check_chunk("a/b").is_err());
        assert!(check_chunk("plant-1").is_ok());
        assert!(check_variable("plant/y").is_ok());
        assert!(check_variable("a//b").unwrap_err().contains("empty chunk"));
    }
}
