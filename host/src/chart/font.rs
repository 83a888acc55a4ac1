//! The font charts are drawn with: a TrueType file loaded at run time (DejaVu Sans by default,
//! Debian's `fonts-dejavu-core`) and registered with plotters once per process. Nothing is
//! built into the binary, and no system font service is asked.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The environment variable that names another font file (a .ttf or .otf).
pub const FONT_ENV: &str = "MULTICON_FONT";

/// The family name charts ask plotters for.
pub const FAMILY: &str = "sans-serif";

/// Where DejaVu Sans is on Debian and Ubuntu (`fonts-dejavu-core`), Arch and Fedora.
const CANDIDATES: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
];

/// The font file to use: the one `MULTICON_FONT` names (which must exist), else the first of the
/// usual DejaVu Sans places that exists. The error says what was looked for and how to fix it.
pub fn find(env: Option<OsString>) -> Result<PathBuf, String> {
    find_among(env, &CANDIDATES)
}

fn find_among(env: Option<OsString>, candidates: &[&str]) -> Result<PathBuf, String> {
    if let Some(path) = env {
        let path = PathBuf::from(path);
        return if path.is_file() {
            Ok(path)
        } else {
            Err(format!("{FONT_ENV}={} is not a font file", path.display()))
        };
    }
    candidates.iter().map(PathBuf::from).find(|p| p.is_file()).ok_or_else(|| {
        format!(
            "no font to draw the charts' text with: none of {} exists. Install DejaVu Sans \
             (Debian/Ubuntu: apt-get install fonts-dejavu-core) or set {FONT_ENV} to a .ttf file",
            candidates.join(", ")
        )
    })
}

/// Find the font, load it and register it with plotters, once per process; later calls return
/// the first call's result.
pub fn ensure() -> Result<&'static Path, String> {
    static LOADED: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    LOADED.get_or_init(|| load(find(std::env::var_os(FONT_ENV))?)).as_ref().map(PathBuf::as_path).map_err(Clone::clone)
}

fn load(path: PathBuf) -> Result<PathBuf, String> {
    let bytes = std::fs::read(&path).map_err(|e| format!("font {}: {e}", path.display()))?;
    // plotters keeps fonts for the life of the process: the one leak is the font file, once.
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    plotters::style::register_font(FAMILY, plotters::style::FontStyle::Normal, bytes)
        .map_err(|_| format!("font {}: not a TrueType or OpenType font", path.display()))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_font_is_an_error_that_says_how_to_install_one() {
        let e = find_among(None, &["/nonexistent/a.ttf", "/nonexistent/b.ttf"]).unwrap_err();
        assert!(e.contains("none of /nonexistent/a.ttf, /nonexistent/b.ttf exists"), "{e}");
        assert!(e.contains("apt-get install fonts-dejavu-core") && e.contains("MULTICON_FONT"), "{e}");
        let e = find(Some("/nonexistent/font.ttf".into())).unwrap_err();
        assert!(e.contains("MULTICON_FONT=/nonexistent/font.ttf is not a font file"), "{e}");
        let file = tempfile::NamedTempFile::new().unwrap();
        assert_eq!(find(Some(file.path().into())).unwrap(), file.path());
        // A file that is not a font is refused when loaded, naming it.
        let e = load(file.path().to_path_buf()).unwrap_err();
        assert!(e.contains("not a TrueType or OpenType font"), "{e}");
    }

    #[test]
    fn without_the_variable_the_dejavu_font_of_this_machine_is_found() {
        // scripts/test installs fonts-dejavu-core: the charts' tests need it.
        match find(None) {
            Ok(path) => assert!(path.ends_with("DejaVuSans.ttf")),
            Err(e) => panic!("{e}"),
        }
    }
}
