//! OpenEXR float images: 32-bit float channels, "Y" (1 channel), "R","G" (2 channels: a
//! vector field such as optical flow, which any viewer shows as red and green) or "R","G","B"
//! (3 channels).
//!
//! Files are compressed losslessly (ZIP over 16 scan lines by default; the run's writer picks a
//! compression per product kind, see [`crate::output::exr_compression`]), so every value, NaN
//! payloads and ±Inf included, reads back bit-exact. Encoding happens in memory and the bytes go to disk
//! through [`atomic::write`].

use std::io::Cursor;
use std::ops::Not;
use std::path::Path;

use exr::prelude::{
    AnyChannel, AnyChannels, Blocks, Encoding, FlatSamples, Image, Layer, LayerAttributes, LineOrder, ReadChannels,
    ReadLayers, SmallVec, WritableImage,
};

use super::atomic;
use crate::error::{Error, Result};
use crate::product::image::ImageF32;

pub use exr::prelude::Compression;

/// The compression of [`encode`] and [`write`] (goldens, tools): ZIP over 16 scan lines.
pub const DEFAULT_COMPRESSION: Compression = Compression::ZIP16;

/// Every lossless compression this writer offers (for the size/time table of `rangesim bench`).
pub const LOSSLESS: [Compression; 5] =
    [Compression::Uncompressed, Compression::RLE, Compression::ZIP1, Compression::ZIP16, Compression::PIZ];

/// Channel names for a 1-, 2- or 3-channel image, in interleaving order.
fn channel_names(channels: u32) -> Option<&'static [&'static str]> {
    match channels {
        1 => Some(&["Y"]),
        2 => Some(&["R", "G"]),
        3 => Some(&["R", "G", "B"]),
        _ => None,
    }
}

/// Checks that `image` has a supported channel count, a non-zero size and matching data length.
fn validate(path: &Path, image: &ImageF32) -> Result<&'static [&'static str]> {
    let names = channel_names(image.channels).ok_or_else(|| {
        Error::format(
            path,
            format!(
                "cannot write a {}-channel float image as EXR: only 1 (Y), 2 (R,G) or 3 (R,G,B) channels are supported",
                image.channels
            ),
        )
    })?;
    if image.width == 0 || image.height == 0 {
        return Err(Error::format(
            path,
            format!("cannot write an empty {}×{} image as EXR", image.width, image.height),
        ));
    }
    let expected = image.width as usize * image.height as usize * image.channels as usize;
    if image.data.len() != expected {
        return Err(Error::format(
            path,
            format!(
                "image data has {} values, expected {}×{}×{} = {expected}",
                image.data.len(),
                image.width,
                image.height,
                image.channels
            ),
        ));
    }
    Ok(names)
}

/// Encodes `image` as a ZIP16 EXR file in memory; `path` only names the file in errors.
pub fn encode(path: &Path, image: &ImageF32) -> Result<Vec<u8>> {
    encode_with(path, image, DEFAULT_COMPRESSION)
}

/// Encodes `image` with `compression` (lossless only: PXR24 and B44 would lose the f32 ground
/// truth). Blocks are compressed on the calling thread: a frame's files are already encoded in
/// parallel, one per task.
pub fn encode_with(path: &Path, image: &ImageF32, compression: Compression) -> Result<Vec<u8>> {
    if compression.is_lossless_for(exr::prelude::SampleType::F32).not() {
        return Err(Error::format(path, format!("{compression} is lossy for 32-bit floats")));
    }
    let names = validate(path, image)?;
    let stride = names.len();
    let channels: Vec<AnyChannel<FlatSamples>> = names
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let plane: Vec<f32> = image.data.iter().skip(c).step_by(stride).copied().collect();
            AnyChannel::new(*name, FlatSamples::F32(plane))
        })
        .collect();
    let layer = Layer::new(
        (image.width as usize, image.height as usize),
        LayerAttributes::default(),
        Encoding { compression, blocks: Blocks::ScanLines, line_order: LineOrder::Increasing },
        AnyChannels::sort(SmallVec::from_vec(channels)),
    );
    let mut bytes = Vec::new();
    Image::from_layer(layer)
        .write()
        .non_parallel()
        .to_buffered(Cursor::new(&mut bytes))
        .map_err(|e| Error::format(path, format!("EXR encoding failed: {e}")))?;
    Ok(bytes)
}

/// Writes `image` to `path` as a ZIP-compressed 32-bit float EXR, atomically.
pub fn write(path: &Path, image: &ImageF32) -> Result<()> {
    atomic::write(path, &encode_with(path, image, DEFAULT_COMPRESSION)?)
}

/// Reads the first layer of an EXR file as a 1-channel (Y, or the only channel), 2-channel
/// (R,G) or 3-channel (R,G,B) float image in row-major order. Half and integer channels are converted to f32.
pub fn read(path: &Path) -> Result<ImageF32> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode(path, &bytes)
}

/// Decodes EXR bytes; `path` only names the file in errors.
pub fn decode(path: &Path, bytes: &[u8]) -> Result<ImageF32> {
    let image = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(Cursor::new(bytes))
        .map_err(|e| Error::format(path, format!("not a readable OpenEXR file: {e}")))?;
    let layer = &image.layer_data;
    let list = &layer.channel_data.list;
    let find = |name: &str| list.iter().find(|c| c.name.eq(name));

    let planes: Vec<&FlatSamples> = match (find("R"), find("G"), find("B"), find("Y")) {
        (Some(r), Some(g), Some(b), _) => vec![&r.sample_data, &g.sample_data, &b.sample_data],
        (Some(r), Some(g), None, None) => vec![&r.sample_data, &g.sample_data],
        (_, _, _, Some(y)) => vec![&y.sample_data],
        _ if list.len() == 1 => vec![&list[0].sample_data],
        _ => {
            let found: Vec<String> = list.iter().map(|c| c.name.to_string()).collect();
            return Err(Error::format(
                path,
                format!("first layer has channels [{}]; expected Y, R,G, R,G,B, or a single channel", found.join(", ")),
            ));
        }
    };

    let (width, height) = (layer.size.width(), layer.size.height());
    let pixels = width * height;
    if planes.iter().any(|p| p.len() != pixels) {
        return Err(Error::format(path, "channel sample count does not match the layer size"));
    }
    let too_big = || Error::format(path, format!("image size {width}×{height} is too large"));
    let width_u32 = u32::try_from(width).map_err(|_| too_big())?;
    let height_u32 = u32::try_from(height).map_err(|_| too_big())?;

    let stride = planes.len();
    let mut data = vec![0.0f32; pixels * stride];
    for (c, plane) in planes.iter().enumerate() {
        for (dst, v) in data.iter_mut().skip(c).step_by(stride).zip(plane.values_as_f32()) {
            *dst = v;
        }
    }
    Ok(ImageF32 { width: width_u32, height: height_u32, channels: stride as u32, data })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    fn specials() -> Vec<f32> {
        vec![
            0.0,
            -0.0,
            1.5,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::from_bits(0x7fc0_1234), // NaN with a payload
            f32::MIN_POSITIVE / 8.0,     // subnormal
            f32::MAX,
            -123.456,
            1e-30,
            42.0,
        ]
    }

    #[test]
    fn round_trip_one_channel_bit_exact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("depth.exr");
        let image = ImageF32 { width: 4, height: 3, channels: 1, data: specials() };
        write(&path, &image).unwrap();
        let back = read(&path).unwrap();
        assert_eq!((back.width, back.height, back.channels), (4, 3, 1));
        assert_eq!(bits(&back.data), bits(&image.data));
    }

    #[test]
    fn round_trip_three_channels_bit_exact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("normals.exr");
        let mut data = specials();
        data.extend(specials().iter().map(|v| -v));
        data.extend((0..12).map(|i| i as f32 * 0.25));
        let image = ImageF32 { width: 3, height: 4, channels: 3, data };
        write(&path, &image).unwrap();
        let back = read(&path).unwrap();
        assert_eq!((back.width, back.height, back.channels), (3, 4, 3));
        assert_eq!(bits(&back.data), bits(&image.data));
    }

    #[test]
    fn round_trip_two_channels_bit_exact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("flow.exr");
        let mut data = specials();
        data.extend(specials().iter().map(|v| -v));
        let image = ImageF32 { width: 4, height: 3, channels: 2, data };
        write(&path, &image).unwrap();
        let back = read(&path).unwrap();
        assert_eq!((back.width, back.height, back.channels), (4, 3, 2));
        assert_eq!(bits(&back.data), bits(&image.data));
    }

    #[test]
    fn larger_image_round_trips() {
        // More than one 16-line ZIP block, with a pattern that compresses.
        let (w, h) = (64u32, 48u32);
        let data: Vec<f32> = (0..w * h).map(|i| if i % 97 == 0 { f32::NAN } else { (i % w) as f32 * 0.01 }).collect();
        let image = ImageF32 { width: w, height: h, channels: 1, data };
        let path = Path::new("mem.exr");
        let back = decode(path, &encode(path, &image).unwrap()).unwrap();
        assert_eq!(bits(&back.data), bits(&image.data));
    }

    #[test]
    fn rejects_unsupported_channel_counts_and_bad_sizes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.exr");
        let four = ImageF32 { width: 1, height: 1, channels: 4, data: vec![0.0; 4] };
        let err = write(&path, &four).unwrap_err().to_string();
        assert!(err.contains("4-channel") && err.contains("x.exr"), "{err}");
        let short = ImageF32 { width: 2, height: 2, channels: 1, data: vec![0.0; 3] };
        assert!(write(&path, &short).is_err());
        let empty = ImageF32 { width: 0, height: 2, channels: 1, data: vec![] };
        assert!(write(&path, &empty).is_err());
        assert!(!path.exists());
    }

    #[test]
    fn read_errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("junk.exr");
        std::fs::write(&path, b"definitely not an exr").unwrap();
        let err = read(&path).unwrap_err().to_string();
        assert!(err.contains("junk.exr"), "{err}");
        let missing = dir.path().join("missing.exr");
        let err = read(&missing).unwrap_err().to_string();
        assert!(err.contains("missing.exr"), "{err}");
    }
}
