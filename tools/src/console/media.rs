//! The media type of a POST body: `application/json`, parsed, not matched by prefix.
//!
//! Owns: the `Content-Type` grammar of RFC 9110 §8.3.1 (`type "/" subtype *( OWS ";" OWS
//! [ name "=" ( token / quoted-string ) ] )`, type, subtype and parameter names
//! case-insensitive) and the rule that the body is JSON: `application/json`, with any
//! well-formed parameters, a `charset` only as `utf-8` (JSON is UTF-8, RFC 8259 §8.1, and the
//! body is read as such).
//! Never: guesses a type from the body.

/// RFC 9110 §5.6.2 `tchar`.
fn is_tchar(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b"!#$%&'*+-.^_`|~".contains(&b)
}

fn is_token(s: &str) -> bool {
    !s.is_empty() && s.bytes().all(is_tchar)
}

fn ows(s: &str) -> &str {
    s.trim_start_matches([' ', '\t'])
}

/// A quoted-string at the start of `s`: (its value, the rest).
fn quoted(s: &str) -> Option<(String, &str)> {
    let mut value = String::new();
    let mut chars = s.strip_prefix('"')?.char_indices();
    while let Some((i, c)) = chars.next() {
        match c {
            '"' => return Some((value, &s[i + 2..])),
            '\\' => value.push(chars.next()?.1),
            c if c == '\t' || (' '..='~').contains(&c) => value.push(c),
            _ => return None,
        }
    }
    None
}

/// The parameters after the type: (name in lower case, value); None if malformed.
fn parameters(mut s: &str) -> Option<Vec<(String, String)>> {
    let mut out = Vec::new();
    loop {
        s = ows(s);
        if s.is_empty() {
            return Some(out);
        }
        s = ows(s.strip_prefix(';')?);
        if s.is_empty() || s.starts_with(';') {
            continue;
        }
        let (name, rest) = s.split_once('=')?;
        if !is_token(name) {
            return None;
        }
        let (value, rest) = if rest.starts_with('"') {
            quoted(rest)?
        } else {
            let end = rest.find([';', ' ', '\t']).unwrap_or(rest.len());
            let v = &rest[..end];
            if !is_token(v) {
                return None;
            }
            (v.to_string(), &rest[end..])
        };
        out.push((name.to_ascii_lowercase(), value));
        s = rest;
    }
}

/// Ok if `value` (a Content-Type header) says the body is JSON; else what is wrong.
pub fn check_json(value: &str) -> Result<(), String> {
    let expected =
        "a POST body must be application/json (parameters such as ; charset=utf-8 allowed)";
    let value = value.trim_matches([' ', '\t']);
    let end = value.find([';', ' ', '\t']).unwrap_or(value.len());
    let (essence, rest) = value.split_at(end);
    let well_formed = essence
        .split_once('/')
        .is_some_and(|(t, s)| is_token(t) && is_token(s));
    let Some(params) = parameters(rest).filter(|_| well_formed) else {
        return Err(format!("{expected}; {value:?} is not a media type"));
    };
    if !essence.eq_ignore_ascii_case("application/json") {
        return Err(format!("{expected}, not {essence:?}"));
    }
    for (name, v) in &params {
        if name == "charset" && !v.eq_ignore_ascii_case("utf-8") {
            return Err(format!(
                "{expected}; charset {v:?}: JSON is UTF-8, and the body is read as UTF-8"
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_application_json_with_well_formed_parameters_is_json() {
        for ok in [
            "application/json",
            "Application/JSON",
            "application/json; charset=utf-8",
            "application/json;charset=UTF-8",
            "application/json ; charset=\"utf-8\"",
            "application/json; charset=utf-8; x=\"a;b \\\" c\"",
            "application/json;",
        ] {
            assert_eq!(check_json(ok), Ok(()), "{ok}");
        }
        for bad in [
            "",
            "application/jsonx",
            "application/json-patch+json",
            "application/json+x",
            "application/jsonp; charset=utf-8",
            "text/json",
            "application/x-www-form-urlencoded",
            "text/plain; application/json",
            "application/json x",
            "application/json; charset",
            "application/json; charset=latin-1",
            "application/json; charset=\"utf-8",
            "application /json",
            "application/",
            "/json",
            "application/json/x",
        ] {
            let e = check_json(bad).unwrap_err();
            assert!(
                e.starts_with("a POST body must be application/json"),
                "{bad}: {e}"
            );
        }
    }
}
