//! The plugin templates (`host/templates/`), built into the binary, and their rendering.
//!
//! A template is text with `{{key}}` placeholders; [`render`] replaces each with its value and
//! refuses to leave one unreplaced (a template that asks for a key nobody gives is a bug here,
//! not the user's).

use super::Lang;

/// One file of a template: its path in the plugin's directory (placeholders allowed) and text.
pub struct TemplateFile {
    /// Relative path, e.g. `src/lib.rs` or `{{name}}.toml`.
    pub path: &'static str,
    /// The text with its placeholders.
    pub text: &'static str,
}

const CONFIG: &str = include_str!("../../templates/plugin.toml");

const RUST: &[TemplateFile] = &[
    TemplateFile { path: "Cargo.toml", text: include_str!("../../templates/plugin-rust/Cargo.toml") },
    TemplateFile { path: "src/lib.rs", text: include_str!("../../templates/plugin-rust/src/lib.rs") },
    TemplateFile { path: "src/tests.rs", text: include_str!("../../templates/plugin-rust/src/tests.rs") },
    TemplateFile { path: "README.md", text: include_str!("../../templates/plugin-rust/README.md") },
    TemplateFile { path: "{{name}}.toml", text: CONFIG },
];

const C: &[TemplateFile] = &[
    TemplateFile { path: "{{name}}.c", text: include_str!("../../templates/plugin-c/plugin.c") },
    TemplateFile { path: "test_{{name}}.c", text: include_str!("../../templates/plugin-c/test.c") },
    TemplateFile { path: "Makefile", text: include_str!("../../templates/plugin-c/Makefile") },
    TemplateFile { path: "README.md", text: include_str!("../../templates/plugin-c/README.md") },
    TemplateFile { path: "{{name}}.toml", text: CONFIG },
];

/// The files of the template for `lang`.
pub fn files(lang: Lang) -> &'static [TemplateFile] {
    match lang {
        Lang::Rust => RUST,
        Lang::C => C,
    }
}

/// `text` with every `{{key}}` of `values` replaced; an error naming the first placeholder left.
pub fn render(text: &str, values: &[(&str, &str)]) -> Result<String, String> {
    let mut out = text.to_string();
    for (key, value) in values {
        out = out.replace(&format!("{{{{{key}}}}}"), value);
    }
    match placeholder(&out) {
        Some(left) => Err(format!("template placeholder {{{{{left}}}}} has no value")),
        None => Ok(out),
    }
}

/// The first `{{identifier}}` in `text`.
fn placeholder(text: &str) -> Option<&str> {
    let mut rest = text;
    while let Some(start) = rest.find("{{") {
        let after = &rest[start + 2..];
        let end = after.find("}}")?;
        let key = &after[..end];
        if !key.is_empty() && key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Some(key);
        }
        rest = after;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placeholders_are_replaced_and_one_left_is_an_error() {
        assert_eq!(render("a {{x}} b {{x}}", &[("x", "1")]).unwrap(), "a 1 b 1");
        assert_eq!(render("{{x}} {{y}}", &[("x", "1")]).unwrap_err(), "template placeholder {{y}} has no value");
        assert_eq!(render("format!(\"{{}}\")", &[]).unwrap(), "format!(\"{{}}\")", "not a placeholder");
    }
}
