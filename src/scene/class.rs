//! Semantic classes: what a surface is (`car`, `road`, `building`…), for the per-pixel and
//! per-point labels. A `[[mesh]]` entry's `class` labels its triangles and a
//! `[material."Name"]` table's `class` labels that material's, winning over the mesh's; the rest
//! is `unlabeled` (0). Names of the SemanticKITTI label set (Behley et al. 2019,
//! `semantic-kitti.yaml`) keep its ids and colours, so the labels read as that dataset's; any
//! other name gets an id from 1000 up, in the order the scene file first names it, and a colour
//! of its own (hues a golden angle apart). The manifest lists the scene's classes (`classes`: id, name, colour).

use crate::error::Result;
use crate::keys::Ctx;

/// A class: its id in the label images and files, its name and its preview colour (RGB).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Class {
    /// Label id (0: unlabeled).
    pub id: u16,
    /// Name.
    pub name: String,
    /// Preview colour, RGB.
    pub color: [u8; 3],
}

/// The id of surfaces no class names.
pub const UNLABELED: u16 = 0;

/// A SemanticKITTI `.label` value: `class` in the low 16 bits, `instance` in the high 16.
pub fn pack(class: u16, instance: u16) -> u32 {
    class as u32 | (instance as u32) << 16
}

/// The class and instance of a packed label ([`pack`]).
pub fn unpack(label: u32) -> (u16, u16) {
    (label as u16, (label >> 16) as u16)
}

/// The first id of a class outside the SemanticKITTI set.
pub const FIRST_CUSTOM: u16 = 1000;

/// The SemanticKITTI label set: id, name, colour (RGB; the dataset's yaml lists BGR).
pub const SEMANTIC_KITTI: [(u16, &str, [u8; 3]); 26] = [
    (0, "unlabeled", [0, 0, 0]),
    (1, "outlier", [255, 0, 0]),
    (10, "car", [100, 150, 245]),
    (11, "bicycle", [100, 230, 245]),
    (13, "bus", [100, 80, 250]),
    (15, "motorcycle", [30, 60, 150]),
    (16, "on-rails", [0, 0, 255]),
    (18, "truck", [80, 30, 180]),
    (20, "other-vehicle", [0, 0, 255]),
    (30, "person", [255, 30, 30]),
    (31, "bicyclist", [255, 40, 200]),
    (32, "motorcyclist", [150, 30, 90]),
    (40, "road", [255, 0, 255]),
    (44, "parking", [255, 150, 255]),
    (48, "sidewalk", [75, 0, 75]),
    (49, "other-ground", [175, 0, 75]),
    (50, "building", [255, 200, 0]),
    (51, "fence", [255, 120, 50]),
    (52, "other-structure", [255, 150, 0]),
    (60, "lane-marking", [150, 255, 170]),
    (70, "vegetation", [0, 175, 0]),
    (71, "trunk", [135, 60, 0]),
    (72, "terrain", [150, 240, 80]),
    (80, "pole", [255, 240, 150]),
    (81, "traffic-sign", [255, 0, 0]),
    (99, "other-object", [50, 255, 255]),
];

/// The classes a scene names, `unlabeled` first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Classes {
    list: Vec<Class>,
}

impl Default for Classes {
    fn default() -> Self {
        Classes { list: vec![Class { id: UNLABELED, name: "unlabeled".into(), color: [0, 0, 0] }] }
    }
}

/// The colour of the `i`-th class outside the SemanticKITTI set: bright hues a golden angle
/// (137.5°) apart, so that neighbouring ids look different.
pub fn custom_color(i: usize) -> [u8; 3] {
    let hue = (i as f32 * 137.508) % 360.0 / 60.0;
    let x = 1.0 - (hue % 2.0 - 1.0).abs();
    let (r, g, b) = match hue as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    [r, g, b].map(|c: f32| (55.0 + 200.0 * c) as u8)
}

impl Classes {
    /// The id of class `name` (read at `ctx`'s key `class`), adding it when the scene names it
    /// first. Fails on a name that is not letters, digits, `-` or `_`, or past the last id.
    pub fn resolve(&mut self, name: &str, ctx: &Ctx) -> Result<u16> {
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
            return Err(ctx.err("class", format!("{name:?} is not a class name: use letters, digits, '-' and '_'")));
        }
        if let Some(c) = self.list.iter().find(|c| c.name == name) {
            return Ok(c.id);
        }
        let class = match SEMANTIC_KITTI.iter().find(|(_, n, _)| *n == name) {
            Some(&(id, name, color)) => Class { id, name: name.into(), color },
            None => {
                let used = self.list.iter().filter(|c| c.id >= FIRST_CUSTOM).count();
                let id = u16::try_from(FIRST_CUSTOM as usize + used)
                    .map_err(|_| ctx.err("class", format!("{name:?}: a scene names at most 64 535 classes")))?;
                Class { id, name: name.into(), color: custom_color(used) }
            }
        };
        let id = class.id;
        self.list.push(class);
        Ok(id)
    }

    /// The id of a class already named.
    pub fn id(&self, name: &str) -> Option<u16> {
        self.list.iter().find(|c| c.name == name).map(|c| c.id)
    }

    /// The classes, in the order the scene names them (`unlabeled` first).
    pub fn list(&self) -> &[Class] {
        &self.list
    }

    /// The preview colour of label `id` (black for an id the scene does not name).
    pub fn color(&self, id: u16) -> [u8; 3] {
        self.list.iter().find(|c| c.id == id).map_or([0, 0, 0], |c| c.color)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn semantic_kitti_names_keep_their_ids_and_others_count_from_1000() {
        let path = std::path::Path::new("s.toml");
        let ctx = Ctx::new(path).at("mesh[0]");
        let mut c = Classes::default();
        assert_eq!(c.resolve("car", &ctx).unwrap(), 10);
        assert_eq!(c.resolve("dock", &ctx).unwrap(), 1000);
        assert_eq!(c.resolve("building", &ctx).unwrap(), 50);
        assert_eq!(c.resolve("shelf_2", &ctx).unwrap(), 1001);
        assert_eq!(c.resolve("car", &ctx).unwrap(), 10);
        assert_eq!(c.list().iter().map(|c| c.id).collect::<Vec<_>>(), [0, 10, 1000, 50, 1001]);
        assert_eq!(c.color(10), [100, 150, 245]);
        assert_ne!(c.color(1000), [0, 0, 0]);
        let e = c.resolve("a car", &ctx).unwrap_err().to_string();
        assert!(e.contains("s.toml") && e.contains("mesh[0].class") && e.contains("letters, digits"), "{e}");
    }
}
