//! Bounds-checked accessor reads: every offset, stride and count is checked against
//! the buffer view and the buffer before a byte is read or a vector allocated.

use glam::{Vec2, Vec3};
use gltf::accessor::{DataType, Dimensions};

use super::MAX_ACCESSOR_ELEMENTS;

/// The element bytes of an accessor: `count` elements of `element_size` bytes, `stride`
/// apart, starting at `bytes[0]`.
struct Elements<'a> {
    bytes: &'a [u8],
    stride: usize,
    count: usize,
}

impl Elements<'_> {
    fn element(&self, i: usize) -> &[u8] {
        &self.bytes[i * self.stride..]
    }
}

fn elements<'a>(
    accessor: &gltf::Accessor,
    buffers: &'a [Vec<u8>],
    data_types: &[DataType],
    dimensions: Dimensions,
) -> Result<Elements<'a>, String> {
    if accessor.sparse().is_some() {
        return Err("sparse accessors are not supported".into());
    }
    if !data_types.contains(&accessor.data_type()) || accessor.dimensions() != dimensions {
        return Err(format!(
            "holds {:?} {:?}, expected {:?} of {:?}",
            accessor.dimensions(),
            accessor.data_type(),
            dimensions,
            data_types
        ));
    }
    let count = accessor.count();
    if count > MAX_ACCESSOR_ELEMENTS {
        return Err(format!("count {count} is above the limit of {MAX_ACCESSOR_ELEMENTS}"));
    }
    let view = accessor.view().ok_or("has no buffer view")?;
    let view_bytes = view_bytes(&view, buffers)?;
    let element_size = accessor.data_type().size() * dimensions.multiplicity();
    let stride = view.stride().unwrap_or(element_size);
    if stride < element_size {
        return Err(format!(
            "byte stride {stride} is smaller than the element size {element_size}"
        ));
    }
    let span = match count {
        0 => 0,
        n => (n - 1)
            .checked_mul(stride)
            .and_then(|b| b.checked_add(element_size))
            .ok_or("accessor range overflows")?,
    };
    let needed = span.checked_add(accessor.offset()).ok_or("accessor range overflows")?;
    if needed > view.length() {
        return Err(format!(
            "needs {needed} bytes of buffer view {}, which holds {}",
            view.index(),
            view.length()
        ));
    }
    let start = accessor.offset();
    Ok(Elements {
        bytes: &view_bytes[start..start + span],
        stride,
        count,
    })
}

/// The bytes of buffer view `view` (an accessor's, or an image's), checked against
/// its buffer.
pub(super) fn view_bytes<'a>(view: &gltf::buffer::View, buffers: &'a [Vec<u8>]) -> Result<&'a [u8], String> {
    let buffer = buffers.get(view.buffer().index()).ok_or("refers to a missing buffer")?;
    let view_end = view
        .offset()
        .checked_add(view.length())
        .ok_or("buffer view range overflows")?;
    if view_end > buffer.len() {
        return Err(format!(
            "buffer view {} ends at byte {view_end}, past the end of its {}-byte buffer",
            view.index(),
            buffer.len()
        ));
    }
    Ok(&buffer[view.offset()..view_end])
}

fn f32_at(bytes: &[u8], offset: usize) -> f32 {
    f32::from_le_bytes([bytes[offset], bytes[offset + 1], bytes[offset + 2], bytes[offset + 3]])
}

/// The float, signed or unsigned 8- and 16-bit component types of vertex attributes
/// (`KHR_mesh_quantization` allows the integer ones for positions, normals and
/// texture coordinates).
const ATTRIBUTE_TYPES: [DataType; 5] = [DataType::F32, DataType::I8, DataType::U8, DataType::I16, DataType::U16];

/// Component `c` of an element of `data_type` (one of [`ATTRIBUTE_TYPES`]) as a
/// float: normalised integers map to `[0, 1]` (unsigned) or `[-1, 1]` (signed, with
/// `max(c / (2^(n-1) - 1), -1)`) as glTF defines; other integers keep their value.
fn attribute_component(e: &[u8], c: usize, data_type: DataType, normalized: bool) -> f32 {
    let (value, scale) = match data_type {
        DataType::I8 => (f32::from(e[c] as i8), 127.0),
        DataType::U8 => (f32::from(e[c]), 255.0),
        DataType::I16 => (f32::from(i16::from_le_bytes([e[2 * c], e[2 * c + 1]])), 32767.0),
        DataType::U16 => (f32::from(u16::from_le_bytes([e[2 * c], e[2 * c + 1]])), 65535.0),
        _ => return f32_at(e, 4 * c),
    };
    if normalized { (value / scale).max(-1.0) } else { value }
}

/// Reads a VEC3 of f32 accessor (keyframed translations and scales).
pub(super) fn read_vec3(accessor: &gltf::Accessor, buffers: &[Vec<u8>]) -> Result<Vec<Vec3>, String> {
    let elements = elements(accessor, buffers, &[DataType::F32], Dimensions::Vec3)?;
    Ok((0..elements.count)
        .map(|i| {
            let e = elements.element(i);
            Vec3::new(f32_at(e, 0), f32_at(e, 4), f32_at(e, 8))
        })
        .collect())
}

/// Reads a vertex attribute of `N` components (`dimensions`): f32, or 8- or 16-bit
/// integers, normalised or not, as `KHR_mesh_quantization` allows.
fn read_attribute<const N: usize>(
    accessor: &gltf::Accessor,
    buffers: &[Vec<u8>],
    dimensions: Dimensions,
) -> Result<Vec<[f32; N]>, String> {
    let elements = elements(accessor, buffers, &ATTRIBUTE_TYPES, dimensions)?;
    let (data_type, normalized) = (accessor.data_type(), accessor.normalized());
    Ok((0..elements.count)
        .map(|i| {
            let e = elements.element(i);
            std::array::from_fn(|c| attribute_component(e, c, data_type, normalized))
        })
        .collect())
}

/// Reads a VEC3 vertex attribute (positions, normals): see [`read_attribute`].
pub(super) fn read_attribute_vec3(accessor: &gltf::Accessor, buffers: &[Vec<u8>]) -> Result<Vec<Vec3>, String> {
    let values = read_attribute::<3>(accessor, buffers, Dimensions::Vec3)?;
    Ok(values.into_iter().map(Vec3::from_array).collect())
}

/// Reads a VEC2 accessor of texture coordinates: f32, normalised u8 or u16 (core
/// glTF), or any 8- or 16-bit integers (`KHR_mesh_quantization`).
pub(super) fn read_texcoords(accessor: &gltf::Accessor, buffers: &[Vec<u8>]) -> Result<Vec<Vec2>, String> {
    let values = read_attribute::<2>(accessor, buffers, Dimensions::Vec2)?;
    Ok(values.into_iter().map(Vec2::from_array).collect())
}

/// Reads a VEC3 or VEC4 accessor of vertex colours (f32, or normalised u8 or u16) as
/// linear RGB; alpha is dropped.
pub(super) fn read_colors(accessor: &gltf::Accessor, buffers: &[Vec<u8>]) -> Result<Vec<Vec3>, String> {
    let dimensions = accessor.dimensions();
    if !matches!(dimensions, Dimensions::Vec3 | Dimensions::Vec4) {
        return Err(format!("holds {dimensions:?} colours, expected Vec3 or Vec4"));
    }
    let elements = elements(
        accessor,
        buffers,
        &[DataType::F32, DataType::U8, DataType::U16],
        dimensions,
    )?;
    let data_type = accessor.data_type();
    if data_type != DataType::F32 && !accessor.normalized() {
        return Err(format!("holds {data_type:?} colours that are not normalised"));
    }
    Ok((0..elements.count)
        .map(|i| {
            let e = elements.element(i);
            let c = |c| attribute_component(e, c, data_type, true);
            Vec3::new(c(0), c(1), c(2))
        })
        .collect())
}

/// Reads a SCALAR accessor of f32 (keyframe times).
pub(super) fn read_scalars(accessor: &gltf::Accessor, buffers: &[Vec<u8>]) -> Result<Vec<f32>, String> {
    let elements = elements(accessor, buffers, &[DataType::F32], Dimensions::Scalar)?;
    Ok((0..elements.count).map(|i| f32_at(elements.element(i), 0)).collect())
}

/// Reads a VEC4 of f32 accessor (rotation keyframes as x, y, z, w).
pub(super) fn read_vec4(accessor: &gltf::Accessor, buffers: &[Vec<u8>]) -> Result<Vec<glam::Vec4>, String> {
    let elements = elements(accessor, buffers, &[DataType::F32], Dimensions::Vec4)?;
    Ok((0..elements.count)
        .map(|i| {
            let e = elements.element(i);
            glam::Vec4::new(f32_at(e, 0), f32_at(e, 4), f32_at(e, 8), f32_at(e, 12))
        })
        .collect())
}

/// Reads a SCALAR accessor of u8, u16 or u32 indices.
pub(super) fn read_indices(accessor: &gltf::Accessor, buffers: &[Vec<u8>]) -> Result<Vec<u32>, String> {
    let elements = elements(
        accessor,
        buffers,
        &[DataType::U8, DataType::U16, DataType::U32],
        Dimensions::Scalar,
    )?;
    let data_type = accessor.data_type();
    Ok((0..elements.count)
        .map(|i| {
            let e = elements.element(i);
            match data_type {
                DataType::U8 => u32::from(e[0]),
                DataType::U16 => u32::from(u16::from_le_bytes([e[0], e[1]])),
                _ => u32::from_le_bytes([e[0], e[1], e[2], e[3]]),
            }
        })
        .collect())
}
