//! A minimal Wavefront OBJ reader for source models (vertices and polygon faces),
//! used by the asset generator to convert the Stanford bunny into glTF.

use glam::Vec3;

use super::Mesh;

/// A malformed OBJ line.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("OBJ line {line}: {message}")]
pub struct ObjError {
    /// 1-based line number.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

/// Parses `v` and `f` records (faces fan-triangulated; `v/vt/vn` and negative indices
/// accepted) and computes smooth normals. Other records are ignored.
pub fn parse_obj(name: &str, text: &str) -> Result<Mesh, ObjError> {
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for (number, raw) in text.lines().enumerate() {
        let line = number + 1;
        let error = |message: String| ObjError { line, message };
        let mut fields = raw.split_whitespace();
        match fields.next() {
            Some("v") => {
                let coords: Vec<f32> = fields
                    .take(3)
                    .map(|f| {
                        f.parse::<f32>()
                            .map_err(|e| error(format!("bad coordinate {f:?}: {e}")))
                    })
                    .collect::<Result<_, _>>()?;
                let [x, y, z] = coords[..] else {
                    return Err(error("a vertex needs three coordinates".into()));
                };
                positions.push(Vec3::new(x, y, z));
            }
            Some("f") => {
                let corners: Vec<u32> = fields
                    .map(|f| {
                        let index_text = f.split('/').next().unwrap_or(f);
                        let index: i64 = index_text.parse().map_err(|e| error(format!("bad index {f:?}: {e}")))?;
                        let resolved = if index < 0 {
                            positions.len() as i64 + index
                        } else {
                            index - 1
                        };
                        if resolved < 0 || resolved >= positions.len() as i64 {
                            return Err(error(format!(
                                "index {index} is outside the {} vertices so far",
                                positions.len()
                            )));
                        }
                        Ok(resolved as u32)
                    })
                    .collect::<Result<_, _>>()?;
                if corners.len() < 3 {
                    return Err(error("a face needs at least three corners".into()));
                }
                for i in 1..corners.len() - 1 {
                    triangles.push([corners[0], corners[i], corners[i + 1]]);
                }
            }
            _ => {}
        }
    }
    Ok(Mesh::with_smooth_normals(name, positions, triangles))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_quads_and_negative_indices() {
        let mesh = parse_obj("q", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1/1 2/2 3/3 -1\n").expect("valid obj");
        assert_eq!(mesh.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn reports_the_bad_line() {
        let err = parse_obj("q", "v 0 0 0\nf 1 2 3\n").expect_err("index out of range");
        assert_eq!(err.line, 2);
    }
}
