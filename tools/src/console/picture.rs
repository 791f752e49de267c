//! Pictures for the page: 8-bit RGB and RGBA PNGs in memory, and `data:` URLs of them.
//!
//! Owns: the PNG encoding the console sends (fast compression: these are made several
//! times a second) and the base64 `data:image/png` URL, so that one JSON answer carries a
//! frame and its masks together and the page never shows a mask over another frame.
//! Never: touches the filesystem.

use base64::Engine;

fn encode(width: u16, height: u16, colour: png::ColorType, data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, u32::from(width), u32::from(height));
    enc.set_color(colour);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    // Writing into a Vec fails only on a size mismatch, which the callers rule out; an
    // empty picture is then what the page gets (it shows nothing, and says nothing wrong).
    let written = enc
        .write_header()
        .and_then(|mut w| w.write_image_data(data).and_then(|()| w.finish()));
    if written.is_err() {
        out.clear();
    }
    out
}

/// An RGB PNG (`data` is width × height × 3 bytes).
pub fn png_rgb(width: u16, height: u16, data: &[u8]) -> Vec<u8> {
    encode(width, height, png::ColorType::Rgb, data)
}

/// An RGBA PNG (`data` is width × height × 4 bytes).
pub fn png_rgba(width: u16, height: u16, data: &[u8]) -> Vec<u8> {
    encode(width, height, png::ColorType::Rgba, data)
}

/// `data:image/png;base64,…`
pub fn data_url(png: &[u8]) -> String {
    let mut s = String::from("data:image/png;base64,");
    base64::engine::general_purpose::STANDARD.encode_string(png, &mut s);
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pngs_decode_to_what_was_encoded() {
        let rgba: Vec<u8> = (0..4 * 3 * 4).map(|i| i as u8).collect();
        let png_bytes = png_rgba(4, 3, &rgba);
        let mut reader = png::Decoder::new(&png_bytes[..]).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (4, 3));
        assert_eq!(&buf[..info.buffer_size()], &rgba[..]);
        // A size mismatch gives an empty picture, not a panic.
        assert!(png_rgb(4, 3, &rgba[..5]).is_empty());
        assert!(data_url(&png_bytes).starts_with("data:image/png;base64,iVBORw0KGgo"));
    }
}
