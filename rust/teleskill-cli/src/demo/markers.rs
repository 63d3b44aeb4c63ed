//! `teleskill demo markers IMAGE`: teleskill's ArUco detector (`teleskill_filters::aruco`, the
//! one the dough demo's perception uses) on a binary PGM (P5, grey) or PPM (P6, RGB) image,
//! printing the markers of `DICT_4X4_50` ids 0–3 as JSON — so the detector can be compared with
//! another (OpenCV's) on any image, e.g. perturbed copies of the demo's camera images.

use std::path::Path;
use teleskill_filters::aruco::{self, rgb_to_grey, DetectorConfig, Dictionary};

/// Largest accepted image side [px] (bounded before allocating).
const MAX_SIDE: usize = aruco::MAX_IMAGE_SIDE;

/// A decoded 8-bit image: grey values, width, height.
pub(super) fn read_pnm(bytes: &[u8]) -> Result<(Vec<u8>, usize, usize), String> {
    let magic = bytes.get(..2).ok_or("empty file")?;
    let channels = match magic {
        b"P5" => 1,
        b"P6" => 3,
        _ => return Err("not a binary PGM (P5) or PPM (P6) image".into()),
    };
    // header: magic, width, height, maxval, separated by whitespace (and # comments), then one
    // whitespace byte before the raster
    let mut pos = 2;
    let mut fields = [0usize; 3];
    for f in fields.iter_mut() {
        loop {
            match bytes.get(pos) {
                Some(b'#') => {
                    while bytes.get(pos).is_some_and(|b| *b != b'\n') {
                        pos += 1;
                    }
                }
                Some(b) if b.is_ascii_whitespace() => pos += 1,
                Some(_) => break,
                None => return Err("truncated header".into()),
            }
        }
        let start = pos;
        while bytes.get(pos).is_some_and(|b| b.is_ascii_digit()) {
            pos += 1;
        }
        let text = std::str::from_utf8(&bytes[start..pos]).map_err(|_| "bad header")?;
        *f = text.parse::<usize>().map_err(|_| format!("bad header field '{text}'"))?;
    }
    let [w, h, maxval] = fields;
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(format!("image size {w}x{h} outside 1..={MAX_SIDE} px"));
    }
    if maxval != 255 {
        return Err(format!("maxval {maxval}: only 8-bit images (255) are read"));
    }
    if !bytes.get(pos).is_some_and(|b| b.is_ascii_whitespace()) {
        return Err("truncated header".into());
    }
    pos += 1;
    let n = w * h * channels;
    let raster = bytes.get(pos..pos + n).ok_or_else(|| format!("truncated raster: {} of {n} bytes", bytes.len().saturating_sub(pos)))?;
    let grey = if channels == 3 { rgb_to_grey(raster) } else { raster.to_vec() };
    Ok((grey, w, h))
}

/// Detects the markers in the image at `path` and returns the JSON text.
pub(super) fn run(path: &Path) -> Result<String, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let (grey, w, h) = read_pnm(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    let found = aruco::detect(&grey, w, h, &Dictionary::aruco_4x4_50_first4(), &DetectorConfig::default()).map_err(|e| format!("{}: {e}", path.display()))?;
    let markers: Vec<serde_json::Value> = found.iter().map(|m| serde_json::json!({"id": m.id, "corners_px": m.corners, "hamming": m.hamming})).collect();
    let v = serde_json::json!({
        "image": path.display().to_string(), "width": w, "height": h, "dictionary": "DICT_4X4_50", "ids": [0, 1, 2, 3],
        "pixel_convention": "integer coordinates at pixel centres (OpenCV)", "markers": markers,
    });
    serde_json::to_string_pretty(&v).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_pgm_and_ppm_and_refuses_bad_files() {
        let mut pgm = b"P5\n# comment\n3 2\n255\n".to_vec();
        pgm.extend_from_slice(&[1, 2, 3, 4, 5, 6]);
        assert_eq!(read_pnm(&pgm).unwrap(), (vec![1, 2, 3, 4, 5, 6], 3, 2));
        let mut ppm = b"P6 1 1 255 ".to_vec();
        ppm.extend_from_slice(&[255, 255, 255]);
        assert_eq!(read_pnm(&ppm).unwrap(), (vec![255], 1, 1));
        assert!(read_pnm(b"").is_err());
        assert!(read_pnm(b"P2 1 1 255 0").is_err());
        assert!(read_pnm(b"P5 2 2 255 \x00").unwrap_err().contains("truncated"));
        assert!(read_pnm(b"P5 99999999 99999999 255 ").unwrap_err().contains("outside"));
        assert!(read_pnm(b"P5 1 1 65535 \x00\x00").is_err());
        assert!(read_pnm(b"P5 1 1").is_err());
    }
}
