//! The Multicon workspace a new plugin is created in, if any: found by walking up from the
//! plugin's directory, and given the plugin as a member.

use std::path::{Path, PathBuf};

/// A Multicon checkout: a `Cargo.toml` with a `[workspace]` table next to an `sdk/` that is the
/// `multicon-sdk` crate.
pub struct Workspace {
    /// The directory of the workspace's `Cargo.toml`.
    pub root: PathBuf,
    manifest: String,
}

impl Workspace {
    /// The Multicon workspace `dir` lies in (`dir` itself or an ancestor), if any.
    pub fn containing(dir: &Path) -> Option<Workspace> {
        dir.ancestors().find_map(|d| {
            let manifest = std::fs::read_to_string(d.join("Cargo.toml")).ok()?;
            let table: toml::Table = toml::from_str(&manifest).ok()?;
            (table.contains_key("workspace") && is_sdk(&d.join("sdk")))
                .then(|| Workspace { root: d.to_path_buf(), manifest })
        })
    }

    /// The path of the workspace's `Cargo.toml`.
    pub fn manifest_path(&self) -> PathBuf {
        self.root.join("Cargo.toml")
    }

    /// The workspace's members as written in `members`.
    pub fn members(&self) -> Vec<String> {
        members_of(&self.manifest)
    }

    /// The member whose package is called `package`, if any.
    pub fn member_named(&self, package: &str) -> Option<String> {
        self.members().into_iter().find(|m| package_name(&self.root.join(m)).as_deref() == Some(package))
    }

    /// The manifest's text with `member` appended to `[workspace] members`, the rest as written.
    pub fn with_member(&self, member: &str) -> Result<String, String> {
        let cannot =
            |why: &str| format!("cannot add \"{member}\" to the members in {}: {why}", self.manifest_path().display());
        let edited = append_member(&self.manifest, member).ok_or_else(|| cannot("no members = [...] list found"))?;
        if !members_of(&edited).iter().any(|m| m == member) {
            return Err(cannot("the edited file does not list it (add it by hand)"));
        }
        Ok(edited)
    }
}

/// True when `dir` holds the `multicon-sdk` crate.
pub fn is_sdk(dir: &Path) -> bool {
    package_name(dir).as_deref() == Some("multicon-sdk") && dir.join("include/multicon.h").is_file()
}

/// The package name in `dir/Cargo.toml`.
fn package_name(dir: &Path) -> Option<String> {
    let table: toml::Table = toml::from_str(&std::fs::read_to_string(dir.join("Cargo.toml")).ok()?).ok()?;
    Some(table.get("package")?.get("name")?.as_str()?.to_string())
}

fn members_of(manifest: &str) -> Vec<String> {
    let Ok(table) = toml::from_str::<toml::Table>(manifest) else { return Vec::new() };
    let members = table.get("workspace").and_then(|w| w.get("members")).and_then(|m| m.as_array());
    members.map(|m| m.iter().filter_map(|v| v.as_str().map(str::to_string)).collect()).unwrap_or_default()
}

/// Insert `"member"` as the last entry of the first `members = [...]` array, keeping the file's
/// layout: on a line of its own in a multi-line list (after the last entry's comment, if any),
/// after a comma in a one-line list.
fn append_member(manifest: &str, member: &str) -> Option<String> {
    let mut offset = 0;
    let mut open = None;
    for line in manifest.split_inclusive('\n') {
        let t = line.trim_start();
        if t.strip_prefix("members").is_some_and(|r| r.trim_start().starts_with('=')) {
            open = Some(offset + line.find('[')?);
            break;
        }
        offset += line.len();
    }
    let open = open?;
    let (close, last) = scan_array(&manifest[open..])?;
    let (close, last) = (open + close, last.map(|l| open + l));
    let entry = format!("\"{member}\"");
    let mut out = manifest.to_string();
    if !manifest[open..close].contains('\n') {
        let text = match last {
            Some(l) if manifest.as_bytes()[l] == b',' => format!(" {entry}"),
            Some(_) => format!(", {entry}"),
            None => entry,
        };
        out.insert_str(close, &text);
        return Some(out);
    }
    // Multi-line: a line of its own, indented as the first entry, after the last entry's line.
    let first = manifest[open + 1..close].lines().find(|l| !l.trim().is_empty());
    let indent = first.map(|l| &l[..l.len() - l.trim_start().len()]).unwrap_or("    ");
    let Some(last) = last else {
        out.insert_str(open + 1, &format!("\n{indent}{entry},"));
        return Some(out);
    };
    let end_of_line = (last..close).find(|&i| manifest.as_bytes()[i] == b'\n').unwrap_or(close);
    out.insert_str(end_of_line, &format!("\n{indent}{entry},"));
    if manifest.as_bytes()[last] != b',' {
        out.insert(last + 1, ',');
    }
    Some(out)
}

/// In `text`, which starts with `[`: the offset of the bracket that closes it and of the last
/// character of its last entry (strings and comments understood), `None` when it is empty.
fn scan_array(text: &str) -> Option<(usize, Option<usize>)> {
    let mut depth = 0usize;
    let mut last = None;
    let mut chars = text.char_indices();
    while let Some((i, c)) = chars.next() {
        match c {
            '[' => depth += 1,
            ']' => {
                depth -= 1;
                if depth == 0 {
                    return Some((i, last));
                }
            }
            '"' | '\'' => {
                for (j, d) in chars.by_ref() {
                    if d == c {
                        last = Some(j);
                        break;
                    }
                }
            }
            '#' => {
                for (_, d) in chars.by_ref() {
                    if d == '\n' {
                        break;
                    }
                }
            }
            c if depth == 1 && !c.is_whitespace() => last = Some(i),
            _ => {}
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_member_is_appended_keeping_the_layout() {
        let multi =
            "[workspace]\nresolver = \"3\"\nmembers = [\n    \"host\",\n    \"sdk\", # the SDK [1]\n]\n\n[x]\ny = 1\n";
        assert_eq!(
            append_member(multi, "plugins/new").unwrap(),
            "[workspace]\nresolver = \"3\"\nmembers = [\n    \"host\",\n    \"sdk\", # the SDK [1]\n    \"plugins/new\",\n]\n\n[x]\ny = 1\n"
        );
        let no_comma = "[workspace]\nmembers = [\n  \"host\"\n]\n";
        assert_eq!(append_member(no_comma, "p").unwrap(), "[workspace]\nmembers = [\n  \"host\",\n  \"p\",\n]\n");
        assert_eq!(
            append_member("[workspace]\nmembers = [\"a\", \"b\"]\n", "c").unwrap(),
            "[workspace]\nmembers = [\"a\", \"b\", \"c\"]\n"
        );
        assert_eq!(append_member("[workspace]\nmembers = []\n", "c").unwrap(), "[workspace]\nmembers = [\"c\"]\n");
        assert_eq!(append_member("[workspace]\n", "c"), None);
    }

    #[test]
    fn this_checkout_is_a_multicon_workspace_whatever_directory_below_it() {
        let here = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
        let ws = Workspace::containing(&here).expect("host/src is in the workspace");
        assert_eq!(ws.root, Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap());
        assert!(ws.members().iter().any(|m| m == "plugins/tf"));
        assert_eq!(ws.member_named("multicon-act-tf").as_deref(), Some("plugins/tf"));
        let edited = ws.with_member("plugins/new_one").unwrap();
        assert_eq!(members_of(&edited).last().map(String::as_str), Some("plugins/new_one"));
        assert_eq!(members_of(&edited).len(), ws.members().len() + 1);
        assert!(Workspace::containing(Path::new("/")).is_none());
    }
}
