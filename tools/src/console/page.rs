//! The page, embedded: its HTML, script and style are compiled into the binary.
//!
//! Owns: the assets under `page/` (`index.html`, `console.js`, `console.css`) and their
//! content types. The page loads nothing else: no framework, no font, no address outside
//! this server (the content security policy of `http` enforces it), so it works offline.
//! Never: reads a file at run time.

const INDEX: &str = include_str!("page/index.html");
const SCRIPT: &str = include_str!("page/console.js");
const STYLE: &str = include_str!("page/console.css");

/// The content type and bytes of the asset at `path`.
pub fn asset(path: &str) -> Option<(&'static str, &'static [u8])> {
    match path {
        "/" => Some(("text/html; charset=utf-8", INDEX.as_bytes())),
        "/console.js" => Some(("text/javascript; charset=utf-8", SCRIPT.as_bytes())),
        "/console.css" => Some(("text/css; charset=utf-8", STYLE.as_bytes())),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_names_only_its_own_assets() {
        assert!(INDEX.contains("src=\"/console.js\"") && INDEX.contains("href=\"/console.css\""));
        for text in [INDEX, SCRIPT, STYLE] {
            // The SVG namespace is a name, not an address that is fetched.
            let text = text.replace("'http://www.w3.org/2000/svg'", "");
            assert!(
                !text.contains("http://") && !text.contains("https://"),
                "{text}"
            );
            assert!(!text.contains("import ") && !text.contains("@import"));
        }
        assert!(asset("/nope").is_none());
    }
}
