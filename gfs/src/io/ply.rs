//! PLY point clouds with named scalar fields (the format CloudCompare opens), built on
//! `ply-rs-bw`.
//!
//! Reading accepts ASCII and binary (little or big endian) files with `float` or `double`
//! `x`, `y`, `z` and any further scalar vertex properties; other elements (faces) are
//! skipped. Organized clouds carry their grid as PCL does: `obj_info num_cols W` and
//! `obj_info num_rows H`, points row-major, NaN where a pixel is invalid.

use std::io::BufReader;
use std::path::Path;
use std::rc::Rc;

use nalgebra::Point3;
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{
    Addable, ElementDef, Encoding, Ply, Property, PropertyAccess, PropertyDef, PropertyType,
    ScalarType,
};
use ply_rs_bw::writer::Writer;

use super::{IoError, write_atomic};

/// A point cloud with named per-point scalar fields.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PointCloud {
    /// Point coordinates (metres, in whatever frame the producer states).
    pub points: Vec<Point3<f64>>,
    /// Named scalar fields, each with one value per point.
    pub scalars: Vec<(String, Vec<f32>)>,
    /// `(width, height)` when the points form an image grid (row-major).
    pub organized: Option<(usize, usize)>,
}

impl PointCloud {
    /// The values of the scalar field `name`, if present.
    pub fn scalar(&self, name: &str) -> Option<&[f32]> {
        self.scalars
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }
}

/// One element as read: its scalar values in header order (lists read as NaN).
struct Record(Vec<f64>);

impl PropertyAccess for Record {
    fn new() -> Self {
        Record(Vec::with_capacity(8))
    }

    fn set_property(&mut self, _name: &str, property: Property) {
        self.0.push(match property {
            Property::Char(v) => f64::from(v),
            Property::UChar(v) => f64::from(v),
            Property::Short(v) => f64::from(v),
            Property::UShort(v) => f64::from(v),
            Property::Int(v) => f64::from(v),
            Property::UInt(v) => f64::from(v),
            Property::Float(v) => f64::from(v),
            Property::Double(v) => v,
            _ => f64::NAN,
        });
    }
}

/// Reads a PLY point cloud.
pub fn read(path: &Path) -> Result<PointCloud, IoError> {
    let file = std::fs::File::open(path).map_err(|source| IoError::Read {
        path: path.to_owned(),
        source,
    })?;
    let mut reader = BufReader::new(file);
    let parser = Parser::<Record>::new();
    // ply-rs's messages go on with its parser's internal state on further lines: the first
    // line says what is wrong and where.
    let bad = |e: std::io::Error| {
        let message = e.to_string();
        IoError::format(path, format!("not a readable PLY file: {}", message.lines().next().unwrap_or_default().trim()))
    };
    let header = parser.read_header(&mut reader).map_err(bad)?;
    let vertex_def = header
        .elements
        .get("vertex")
        .ok_or_else(|| IoError::format(path, "PLY file has no `vertex` element"))?;
    let names: Vec<&String> = vertex_def.properties.keys().collect();
    let column = |axis: &str| {
        names.iter().position(|n| n.as_str() == axis).ok_or_else(|| {
            IoError::format(path, format!("PLY vertex element has no `{axis}` property"))
        })
    };
    let (ix, iy, iz) = (column("x")?, column("y")?, column("z")?);
    let mut vertices = None;
    for (name, def) in &header.elements {
        let records = parser
            .read_payload_for_element(&mut reader, def, &header)
            .map_err(bad)?;
        if name == "vertex" {
            vertices = Some(records);
            break;
        }
    }
    let vertices = vertices.unwrap_or_default();
    let scalar_columns: Vec<(usize, String)> = vertex_def
        .properties
        .iter()
        .enumerate()
        .filter(|(i, (_, def))| {
            ![ix, iy, iz].contains(i) && matches!(def.data_type, PropertyType::Scalar(_))
        })
        .map(|(i, (name, _))| (i, name.clone()))
        .collect();
    let points = vertices
        .iter()
        .map(|r| Point3::new(r.0[ix], r.0[iy], r.0[iz]))
        .collect();
    let scalars = scalar_columns
        .into_iter()
        .map(|(i, name)| (name, vertices.iter().map(|r| r.0[i] as f32).collect()))
        .collect();
    let info = |key: &str| {
        header.obj_infos.iter().find_map(|line| {
            let mut words = line.split_whitespace();
            (words.next() == Some(key))
                .then(|| words.next().and_then(|v| v.parse::<usize>().ok()))
                .flatten()
        })
    };
    let organized = match (info("num_cols"), info("num_rows")) {
        (Some(w), Some(h)) if w * h == vertices.len() => Some((w, h)),
        (Some(w), Some(h)) => {
            return Err(IoError::format(
                path,
                format!(
                    "organized PLY says {w}x{h} but holds {} points",
                    vertices.len()
                ),
            ));
        }
        _ => None,
    };
    Ok(PointCloud {
        points,
        scalars,
        organized,
    })
}

/// One element as written: a point and its scalar values, looked up by property name.
struct OutRecord {
    point: Point3<f64>,
    values: Vec<f32>,
    names: Rc<Vec<String>>,
}

impl PropertyAccess for OutRecord {
    fn new() -> Self {
        OutRecord {
            point: Point3::origin(),
            values: Vec::new(),
            names: Rc::new(Vec::new()),
        }
    }

    fn get_double(&self, name: &str) -> Option<f64> {
        match name {
            "x" => Some(self.point.x),
            "y" => Some(self.point.y),
            "z" => Some(self.point.z),
            _ => None,
        }
    }

    fn get_float(&self, name: &str) -> Option<f32> {
        let i = self.names.iter().position(|n| n == name)?;
        Some(self.values[i])
    }
}

/// Writes a binary little-endian PLY: `double` x, y, z and a `float` property per scalar
/// field, atomically. Field names must be valid PLY identifiers and every field must have
/// one value per point.
pub fn write_binary(path: &Path, cloud: &PointCloud) -> Result<(), IoError> {
    let n = cloud.points.len();
    for (name, values) in &cloud.scalars {
        if values.len() != n {
            return Err(IoError::format(
                path,
                format!("scalar field `{name}` has {} values for {n} points", values.len()),
            ));
        }
        if name.is_empty()
            || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            || ["x", "y", "z"].contains(&name.as_str())
        {
            return Err(IoError::format(
                path,
                format!("`{name}` is not a usable PLY scalar field name"),
            ));
        }
    }
    if let Some((w, h)) = cloud.organized
        && w * h != n
    {
        return Err(IoError::format(path, format!("organized cloud of {w}x{h} cannot hold {n} points")));
    }
    let mut ply = Ply::<OutRecord>::new();
    ply.header.encoding = Encoding::BinaryLittleEndian;
    ply.header.comments.push("written by spraycell gfs".to_owned());
    if let Some((w, h)) = cloud.organized {
        ply.header.obj_infos.push(format!("num_cols {w}"));
        ply.header.obj_infos.push(format!("num_rows {h}"));
    }
    let mut vertex = ElementDef::new("vertex".to_owned());
    for axis in ["x", "y", "z"] {
        vertex.properties.add(PropertyDef::new(
            axis.to_owned(),
            PropertyType::Scalar(ScalarType::Double),
        ));
    }
    for (name, _) in &cloud.scalars {
        vertex.properties.add(PropertyDef::new(
            name.clone(),
            PropertyType::Scalar(ScalarType::Float),
        ));
    }
    ply.header.elements.add(vertex);
    let names = Rc::new(cloud.scalars.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>());
    let records = cloud
        .points
        .iter()
        .enumerate()
        .map(|(i, p)| OutRecord {
            point: *p,
            values: cloud.scalars.iter().map(|(_, v)| v[i]).collect(),
            names: Rc::clone(&names),
        })
        .collect();
    ply.payload.insert("vertex".to_owned(), records);
    write_atomic(path, |out| Writer::new().write_ply(out, &mut ply).map(|_| ()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> PointCloud {
        PointCloud {
            points: vec![
                Point3::new(1.0, 2.0, 3.0),
                Point3::new(f64::NAN, f64::NAN, f64::NAN),
                Point3::new(-0.5, 0.25, 1e-3),
                Point3::new(4.0, 5.0, 6.0),
            ],
            scalars: vec![
                ("deviation_mm".to_owned(), vec![0.5, f32::NAN, -1.25, 2.0]),
                ("class".to_owned(), vec![1.0, 0.0, 2.0, 1.0]),
            ],
            organized: Some((2, 2)),
        }
    }

    #[test]
    fn binary_round_trip_keeps_fields_and_grid() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("c.ply");
        write_binary(&path, &sample()).expect("write");
        let back = read(&path).expect("read");
        assert_eq!(back.organized, Some((2, 2)));
        assert_eq!(back.points[2], Point3::new(-0.5, 0.25, 1e-3));
        assert!(back.points[1].x.is_nan());
        assert_eq!(back.scalar("class"), Some(&[1.0f32, 0.0, 2.0, 1.0][..]));
        assert_eq!(back.scalar("deviation_mm").expect("field")[2], -1.25);
    }

    #[test]
    fn reads_ascii_float_mesh_files_and_names_missing_axes() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("a.ply");
        std::fs::write(
            &path,
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
             property float z\nproperty uchar red\nelement face 1\n\
             property list uchar int vertex_indices\nend_header\n\
             0 0 0 255\n1 0 0 0\n0 1 0 10\n3 0 1 2\n",
        )
        .expect("write fixture");
        let cloud = read(&path).expect("read");
        assert_eq!(cloud.points.len(), 3);
        assert_eq!(cloud.scalar("red"), Some(&[255.0f32, 0.0, 10.0][..]));
        let bad = dir.path().join("b.ply");
        std::fs::write(&bad, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n")
            .expect("write fixture");
        let err = read(&bad).expect_err("no y");
        assert!(err.to_string().contains("`y`") && err.to_string().contains("b.ply"), "{err}");
    }
}
