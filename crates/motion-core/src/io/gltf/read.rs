//! Reading glTF 2.0 and GLB: checks every reference and byte range, then builds the skeleton, clips
//! and skinned meshes (the conventions are in the parent module's documentation).
//!
//! Over 2 000 lines on purpose: it is one pass from bytes to a checked import, in the order it runs —
//! the JSON's references and enumerations checked before the `gltf` crate sees them, buffers and URIs,
//! accessor reads with every byte range checked, nodes and the rig (joints, baked ancestors, end sites),
//! then the importer (rest pose, animations, meshes). Its helpers are private to this pass; splitting
//! it would only make them visible to each other across files.

#![allow(clippy::wildcard_imports)]

use std::collections::BTreeMap;

use super::*;
use crate::body::clip::slerp_short;
use gltf::accessor::{DataType, Dimensions};
use gltf::animation::{Interpolation, Property};

/// Reads a `.gltf` or `.glb` file (external buffers are looked up beside it).
pub fn read_file(path: &Path, options: &GltfOptions) -> Result<GltfImport, MotionError> {
    let bytes = crate::io::read_file(path)?;
    let name = path.display().to_string();
    let base_dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    read_slice(&bytes, &name, Some(base_dir), options)
}

/// Reads glTF JSON or GLB bytes held in memory; `file` names them in errors.
///
/// External buffer URIs are resolved against `base_dir`; without one, only the GLB `BIN` chunk and
/// `data:` URIs can be used.
pub fn read_slice(
    bytes: &[u8],
    file: &str,
    base_dir: Option<&Path>,
    options: &GltfOptions,
) -> Result<GltfImport, MotionError> {
    if !(options.fps.is_finite() && options.fps > 0.0) {
        return Err(MotionError::invalid(format!(
            "glTF sampling rate {} fps is not a positive number",
            options.fps
        )));
    }
    // The gltf crate trusts some indices it does not validate (an animation channel's node, a
    // primitive's attributes): every reference is checked here first.
    if let Some(root) = raw_json(bytes) {
        check_references(&root).map_err(|m| format_error(file, m))?;
    }
    let gltf = gltf::Gltf::from_slice(bytes).map_err(|e| format_error(file, e.to_string()))?;
    let buffers = load_buffers(
        &gltf.document,
        gltf.blob.as_deref(),
        file,
        base_dir,
        options.allow_outside_uris,
    )?;
    let data = Data {
        file,
        doc: &gltf.document,
        buffers,
    };
    data.check_layout()?;
    let mut import = Importer::new(&data, options)?.run()?;
    match read_materials(bytes, &data, base_dir, options.allow_outside_uris) {
        Ok(materials) => import.materials = materials,
        Err(why) => {
            import
                .notes
                .push(format!("materials and textures left out: {why}"));
            for mesh in import.meshes.iter_mut().chain(&mut import.rigid_meshes) {
                mesh.material = None;
            }
        }
    }
    Ok(import)
}

/// The elements of the array `value[key]`, numbered (none when it is missing or not an array).
pub(super) fn entries<'v>(value: &'v Value, key: &str) -> impl Iterator<Item = (usize, &'v Value)> {
    value
        .get(key)
        .and_then(Value::as_array)
        .into_iter()
        .flatten()
        .enumerate()
}

/// Checks that every index in a glTF document refers to an element that exists; the error names the
/// JSON path (`animations[0].channels[2].target.node: 9999 is not below 58 (nodes)`).
pub(super) fn check_references(root: &Value) -> Result<(), String> {
    let count = |key: &str| root.get(key).and_then(Value::as_array).map_or(0, Vec::len);
    let check =
        |value: Option<&Value>, path: &str, target: &str, len: usize| -> Result<(), String> {
            match value {
                None | Some(Value::Null) => Ok(()),
                Some(v) => match v.as_u64() {
                    Some(i) if usize::try_from(i).is_ok_and(|i| i < len) => Ok(()),
                    _ => Err(format!(
                        "{path}: {} is not below {len} ({target})",
                        short(&v.to_string())
                    )),
                },
            }
        };
    let items = |key: &str| -> Vec<&Value> {
        root.get(key)
            .and_then(Value::as_array)
            .map(|a| a.iter().collect())
            .unwrap_or_default()
    };
    let (nodes, meshes, skins, accessors) = (
        count("nodes"),
        count("meshes"),
        count("skins"),
        count("accessors"),
    );
    let (views, buffers, materials, textures) = (
        count("bufferViews"),
        count("buffers"),
        count("materials"),
        count("textures"),
    );
    let (images, samplers, cameras, scenes) = (
        count("images"),
        count("samplers"),
        count("cameras"),
        count("scenes"),
    );
    check(root.get("scene"), "scene", "scenes", scenes)?;
    for (i, scene) in items("scenes").iter().enumerate() {
        for (k, n) in entries(scene, "nodes") {
            check(Some(n), &format!("scenes[{i}].nodes[{k}]"), "nodes", nodes)?;
        }
    }
    for (i, node) in items("nodes").iter().enumerate() {
        let at = |f: &str| format!("nodes[{i}].{f}");
        check(node.get("mesh"), &at("mesh"), "meshes", meshes)?;
        check(node.get("skin"), &at("skin"), "skins", skins)?;
        check(node.get("camera"), &at("camera"), "cameras", cameras)?;
        for (k, c) in entries(node, "children") {
            check(Some(c), &at(&format!("children[{k}]")), "nodes", nodes)?;
        }
    }
    for (i, mesh) in items("meshes").iter().enumerate() {
        for (p, prim) in entries(mesh, "primitives") {
            let at = |f: &str| format!("meshes[{i}].primitives[{p}].{f}");
            if let Some(Value::Object(attributes)) = prim.get("attributes") {
                for (name, a) in attributes {
                    check(
                        Some(a),
                        &at(&format!("attributes.{name}")),
                        "accessors",
                        accessors,
                    )?;
                }
            }
            check(prim.get("indices"), &at("indices"), "accessors", accessors)?;
            check(
                prim.get("material"),
                &at("material"),
                "materials",
                materials,
            )?;
            for (t, target) in entries(prim, "targets") {
                if let Value::Object(attributes) = target {
                    for (name, a) in attributes {
                        check(
                            Some(a),
                            &at(&format!("targets[{t}].{name}")),
                            "accessors",
                            accessors,
                        )?;
                    }
                }
            }
        }
    }
    for (i, skin) in items("skins").iter().enumerate() {
        let at = |f: &str| format!("skins[{i}].{f}");
        check(
            skin.get("inverseBindMatrices"),
            &at("inverseBindMatrices"),
            "accessors",
            accessors,
        )?;
        check(skin.get("skeleton"), &at("skeleton"), "nodes", nodes)?;
        for (k, j) in entries(skin, "joints") {
            check(Some(j), &at(&format!("joints[{k}]")), "nodes", nodes)?;
        }
    }
    for (i, animation) in items("animations").iter().enumerate() {
        let local = animation
            .get("samplers")
            .and_then(Value::as_array)
            .map_or(0, Vec::len);
        for (k, sampler) in entries(animation, "samplers") {
            let at = |f: &str| format!("animations[{i}].samplers[{k}].{f}");
            check(sampler.get("input"), &at("input"), "accessors", accessors)?;
            check(sampler.get("output"), &at("output"), "accessors", accessors)?;
        }
        for (k, channel) in entries(animation, "channels") {
            let at = |f: &str| format!("animations[{i}].channels[{k}].{f}");
            check(
                channel.get("sampler"),
                &at("sampler"),
                "samplers of the animation",
                local,
            )?;
            check(
                channel.get("target").and_then(|t| t.get("node")),
                &at("target.node"),
                "nodes",
                nodes,
            )?;
        }
    }
    // Enumerations the gltf crate unwraps without validating (an unknown channel path panics in it).
    let one_of = |value: Option<&Value>, path: &str, allowed: &[&str]| -> Result<(), String> {
        match value {
            None => Ok(()),
            Some(v) => {
                let text = v.as_str().map_or_else(|| v.to_string(), str::to_owned);
                if allowed.contains(&text.as_str()) {
                    Ok(())
                } else {
                    Err(format!(
                        "{path}: {} is not one of {}",
                        short(&crate::error::escape_control(&v.to_string())),
                        allowed.join(", ")
                    ))
                }
            }
        }
    };
    for (i, animation) in items("animations").iter().enumerate() {
        for (k, sampler) in entries(animation, "samplers") {
            one_of(
                sampler.get("interpolation"),
                &format!("animations[{i}].samplers[{k}].interpolation"),
                &["LINEAR", "STEP", "CUBICSPLINE"],
            )?;
        }
        for (k, channel) in entries(animation, "channels") {
            one_of(
                channel.get("target").and_then(|t| t.get("path")),
                &format!("animations[{i}].channels[{k}].target.path"),
                &["translation", "rotation", "scale", "weights"],
            )?;
        }
    }
    for (i, mesh) in items("meshes").iter().enumerate() {
        for (p, prim) in entries(mesh, "primitives") {
            one_of(
                prim.get("mode"),
                &format!("meshes[{i}].primitives[{p}].mode"),
                &["0", "1", "2", "3", "4", "5", "6"],
            )?;
        }
    }
    for (i, view) in items("bufferViews").iter().enumerate() {
        one_of(
            view.get("target"),
            &format!("bufferViews[{i}].target"),
            &["34962", "34963"],
        )?;
    }
    for (i, accessor) in items("accessors").iter().enumerate() {
        one_of(
            accessor.get("type"),
            &format!("accessors[{i}].type"),
            &["SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3", "MAT4"],
        )?;
        one_of(
            accessor.get("componentType"),
            &format!("accessors[{i}].componentType"),
            &["5120", "5121", "5122", "5123", "5125", "5126"],
        )?;
        if let Some(sparse) = accessor.get("sparse") {
            one_of(
                sparse.get("indices").and_then(|x| x.get("componentType")),
                &format!("accessors[{i}].sparse.indices.componentType"),
                &["5121", "5123", "5125"],
            )?;
        }
    }
    for (i, accessor) in items("accessors").iter().enumerate() {
        let at = |f: &str| format!("accessors[{i}].{f}");
        check(
            accessor.get("bufferView"),
            &at("bufferView"),
            "bufferViews",
            views,
        )?;
        if let Some(sparse) = accessor.get("sparse") {
            check(
                sparse.get("indices").and_then(|x| x.get("bufferView")),
                &at("sparse.indices.bufferView"),
                "bufferViews",
                views,
            )?;
            check(
                sparse.get("values").and_then(|x| x.get("bufferView")),
                &at("sparse.values.bufferView"),
                "bufferViews",
                views,
            )?;
        }
    }
    for (i, view) in items("bufferViews").iter().enumerate() {
        check(
            view.get("buffer"),
            &format!("bufferViews[{i}].buffer"),
            "buffers",
            buffers,
        )?;
    }
    for (i, image) in items("images").iter().enumerate() {
        check(
            image.get("bufferView"),
            &format!("images[{i}].bufferView"),
            "bufferViews",
            views,
        )?;
    }
    for (i, texture) in items("textures").iter().enumerate() {
        check(
            texture.get("source"),
            &format!("textures[{i}].source"),
            "images",
            images,
        )?;
        check(
            texture.get("sampler"),
            &format!("textures[{i}].sampler"),
            "samplers",
            samplers,
        )?;
    }
    for (i, material) in items("materials").iter().enumerate() {
        check_texture_refs(material, &format!("materials[{i}]"), textures)?;
    }
    Ok(())
}

/// Texture references (`…Texture.index`) anywhere inside a material must name a texture.
pub(super) fn check_texture_refs(value: &Value, path: &str, textures: usize) -> Result<(), String> {
    if let Value::Object(map) = value {
        for (key, v) in map {
            let here = format!("{path}.{key}");
            if key.ends_with("Texture")
                && let Some(i) = v.get("index")
                && i.as_u64().is_none_or(|i| (i as usize) >= textures)
            {
                return Err(format!(
                    "{here}.index: {} is not below {textures} (textures)",
                    short(&i.to_string())
                ));
            }
            check_texture_refs(v, &here, textures)?;
        }
    }
    Ok(())
}

/// The JSON of glTF or GLB bytes (the GLB's JSON chunk), as a generic value.
pub(super) fn raw_json(bytes: &[u8]) -> Option<Value> {
    let text = if bytes.starts_with(GLB_MAGIC) {
        let len = u32::from_le_bytes(bytes.get(12..16)?.try_into().ok()?) as usize;
        bytes.get(20..20usize.checked_add(len)?)?
    } else {
        bytes
    };
    serde_json::from_slice(text).ok()
}

/// The MIME type of an encoded image, from its first bytes.
pub(super) fn sniff_image(bytes: &[u8]) -> Option<&'static str> {
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        Some("image/png")
    } else if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        Some("image/jpeg")
    } else if bytes.len() >= 12 && bytes.starts_with(b"RIFF") && bytes.get(8..12) == Some(b"WEBP") {
        Some("image/webp")
    } else if bytes.starts_with(&[0xAB, b'K', b'T', b'X', b' ', b'2', b'0', 0xBB]) {
        Some("image/ktx2")
    } else {
        None
    }
}

/// Names of the extensions used anywhere inside `value`.
pub(super) fn collect_extensions(value: &Value, out: &mut Vec<String>) {
    match value {
        Value::Object(map) => {
            for (key, v) in map {
                if key == "extensions"
                    && let Value::Object(ext) = v
                {
                    for name in ext.keys() {
                        if !out.contains(name) {
                            out.push(name.clone());
                        }
                    }
                }
                collect_extensions(v, out);
            }
        }
        Value::Array(items) => {
            for v in items {
                collect_extensions(v, out);
            }
        }
        _ => {}
    }
}

/// The materials, textures, samplers and images of a file, for [`GltfImport::materials`].
pub(super) fn read_materials(
    bytes: &[u8],
    data: &Data<'_>,
    base_dir: Option<&Path>,
    allow_outside: bool,
) -> Result<GltfMaterials, String> {
    let root = raw_json(bytes).ok_or("the JSON could not be read again")?;
    let list = |key: &str| -> Vec<Value> {
        root.get(key)
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_default()
    };
    let mut images = Vec::new();
    for image in data.doc.images() {
        let i = image.index();
        let (bytes, stated) = match image.source() {
            gltf::image::Source::View { view, mime_type } => {
                let buffer = data
                    .buffers
                    .get(view.buffer().index())
                    .ok_or_else(|| format!("image {i}: no buffer {}", view.buffer().index()))?;
                let range = view.offset()..view.offset().saturating_add(view.length());
                let bytes = buffer
                    .get(range)
                    .ok_or_else(|| format!("image {i}: buffer view {} out of range", view.index()))?
                    .to_vec();
                (bytes, Some(mime_type))
            }
            gltf::image::Source::Uri { uri, mime_type } => (
                load_uri(uri, data.file, base_dir, allow_outside)
                    .map_err(|m| format!("image {i}: {m}"))?,
                mime_type,
            ),
        };
        let mime_type = stated
            .map(str::to_owned)
            .or_else(|| sniff_image(&bytes).map(str::to_owned))
            .ok_or_else(|| format!("image {i}: unknown image type"))?;
        images.push(GltfImage {
            name: image.name().map(str::to_owned),
            mime_type,
            bytes,
        });
    }
    let mut out = GltfMaterials {
        materials: list("materials"),
        textures: list("textures"),
        samplers: list("samplers"),
        images,
        extensions_used: Vec::new(),
        extensions_required: Vec::new(),
    };
    for v in out
        .materials
        .iter()
        .chain(&out.textures)
        .chain(&out.samplers)
    {
        collect_extensions(v, &mut out.extensions_used);
    }
    out.extensions_required = list("extensionsRequired")
        .iter()
        .filter_map(Value::as_str)
        .filter(|e| out.extensions_used.iter().any(|u| u == e))
        .map(str::to_owned)
        .collect();
    Ok(out)
}

pub(super) fn format_error(file: &str, message: impl Into<String>) -> MotionError {
    MotionError::Format {
        file: file.to_owned(),
        message: message.into(),
    }
}

// ---------------------------------------------------------------------------------------------------
// Buffers and accessors
// ---------------------------------------------------------------------------------------------------

pub(super) fn load_buffers<'a>(
    doc: &gltf::Document,
    blob: Option<&'a [u8]>,
    file: &str,
    base_dir: Option<&Path>,
    allow_outside: bool,
) -> Result<Vec<Cow<'a, [u8]>>, MotionError> {
    let mut out = Vec::new();
    for buffer in doc.buffers() {
        let i = buffer.index();
        let bytes: Cow<'a, [u8]> = match buffer.source() {
            gltf::buffer::Source::Bin => Cow::Borrowed(blob.ok_or_else(|| {
                format_error(
                    file,
                    format!("buffer {i} refers to the GLB BIN chunk, but there is none"),
                )
            })?),
            gltf::buffer::Source::Uri(uri) => Cow::Owned(
                load_uri(uri, file, base_dir, allow_outside)
                    .map_err(|m| format_error(file, format!("buffer {i}: {m}")))?,
            ),
        };
        if bytes.len() < buffer.length() {
            return Err(format_error(
                file,
                format!(
                    "buffer {i} declares byteLength {} but only {} bytes are present",
                    buffer.length(),
                    bytes.len()
                ),
            ));
        }
        out.push(bytes);
    }
    Ok(out)
}

pub(super) fn load_uri(
    uri: &str,
    file: &str,
    base_dir: Option<&Path>,
    allow_outside: bool,
) -> Result<Vec<u8>, String> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let Some((header, payload)) = rest.split_once(',') else {
            return Err("malformed data: URI (no comma)".into());
        };
        return if header.ends_with(";base64") {
            decode_base64(payload).ok_or_else(|| "data: URI is not valid base64".to_owned())
        } else {
            percent_decode(payload).ok_or_else(|| "data: URI has a bad %-escape".to_owned())
        };
    }
    if uri.contains("://") || uri.starts_with('/') || uri.contains(':') {
        return Err(format!(
            "URI \"{}\" is not a relative path or data: URI (not supported)",
            short(uri)
        ));
    }
    let Some(dir) = base_dir else {
        return Err(format!(
            "external URI \"{}\" but {file} was read from memory, with no directory to resolve it in",
            short(uri)
        ));
    };
    let decoded =
        percent_decode(uri).ok_or_else(|| format!("URI \"{}\" has a bad %-escape", short(uri)))?;
    let decoded =
        String::from_utf8(decoded).map_err(|_| format!("URI \"{}\" is not UTF-8", short(uri)))?;
    let relative = Path::new(&decoded);
    let confined = !decoded.contains(['\\', '\0', ':'])
        && relative.components().all(|c| {
            matches!(
                c,
                std::path::Component::Normal(_) | std::path::Component::CurDir
            )
        });
    if !confined && !allow_outside {
        return Err(format!(
            "URI \"{}\" leaves the model's folder (only files inside it are read; \
             GltfOptions::allow_outside_uris allows more)",
            short(&crate::error::escape_control(&decoded))
        ));
    }
    let path = dir.join(relative);
    if !allow_outside {
        // A symbolic link inside the folder must not lead out of it either.
        let inside = match (dir.canonicalize(), path.canonicalize()) {
            (Ok(d), Ok(p)) => p.starts_with(d),
            _ => true, // a missing file is reported by the read below
        };
        if !inside {
            return Err(format!(
                "URI \"{}\" resolves outside the model's folder (a symbolic link)",
                short(&crate::error::escape_control(&decoded))
            ));
        }
    }
    crate::io::read_file(&path).map_err(|e| format!("cannot read {e}"))
}

pub(super) fn short(s: &str) -> String {
    if s.chars().count() > 60 {
        format!("{}…", s.chars().take(60).collect::<String>())
    } else {
        s.to_owned()
    }
}

/// Decodes standard or URL-safe base64, with or without padding; whitespace is skipped.
pub(super) fn decode_base64(text: &str) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(text.len() / 4 * 3 + 3);
    let mut acc: u32 = 0;
    let mut bits = 0u32;
    for c in text.bytes() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            b'=' => break,
            b' ' | b'\n' | b'\r' | b'\t' => continue,
            _ => return None,
        };
        acc = (acc << 6) | u32::from(v);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Some(out)
}

/// Decodes `%XX` escapes.
pub(super) fn percent_decode(text: &str) -> Option<Vec<u8>> {
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while let Some(&b) = bytes.get(i) {
        if b == b'%' {
            let hex = std::str::from_utf8(bytes.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b);
            i += 1;
        }
    }
    Some(out)
}

/// The parsed document with its buffers, and checked access to accessor data.
pub(super) struct Data<'a> {
    file: &'a str,
    doc: &'a gltf::Document,
    buffers: Vec<Cow<'a, [u8]>>,
}

/// Byte layout of one accessor element.
#[derive(Clone, Copy)]
pub(super) struct ElementLayout {
    /// Components per element.
    components: usize,
    /// Bytes per component.
    component_size: usize,
    /// Matrix rows (1 for scalars and vectors).
    rows: usize,
    /// Bytes between matrix columns (columns are 4-byte aligned), or between vector components.
    column_stride: usize,
    /// Bytes of one element.
    size: usize,
}

impl ElementLayout {
    fn new(data_type: DataType, dimensions: Dimensions) -> Self {
        let component_size = data_type.size();
        let (rows, columns) = match dimensions {
            Dimensions::Mat2 => (2, 2),
            Dimensions::Mat3 => (3, 3),
            Dimensions::Mat4 => (4, 4),
            other => (1, other.multiplicity()),
        };
        let column_stride = if rows == 1 {
            component_size
        } else {
            (rows * component_size).div_ceil(4) * 4
        };
        Self {
            components: rows * columns,
            component_size,
            rows,
            column_stride,
            size: column_stride * columns,
        }
    }

    /// Byte offset of component `c` inside an element.
    fn offset(&self, c: usize) -> usize {
        (c / self.rows) * self.column_stride + (c % self.rows) * self.component_size
    }
}

pub(super) fn read_component(
    bytes: &[u8],
    at: usize,
    data_type: DataType,
    normalized: bool,
) -> Option<f64> {
    Some(match data_type {
        DataType::I8 => {
            let v = f64::from(i8::from_le_bytes([*bytes.get(at)?]));
            if normalized { (v / 127.0).max(-1.0) } else { v }
        }
        DataType::U8 => {
            let v = f64::from(*bytes.get(at)?);
            if normalized { v / 255.0 } else { v }
        }
        DataType::I16 => {
            let v = f64::from(i16::from_le_bytes(bytes.get(at..at + 2)?.try_into().ok()?));
            if normalized {
                (v / 32767.0).max(-1.0)
            } else {
                v
            }
        }
        DataType::U16 => {
            let v = f64::from(u16::from_le_bytes(bytes.get(at..at + 2)?.try_into().ok()?));
            if normalized { v / 65535.0 } else { v }
        }
        DataType::U32 => {
            let v = f64::from(u32::from_le_bytes(bytes.get(at..at + 4)?.try_into().ok()?));
            if normalized {
                v / f64::from(u32::MAX)
            } else {
                v
            }
        }
        DataType::F32 => f64::from(f32::from_le_bytes(bytes.get(at..at + 4)?.try_into().ok()?)),
    })
}

impl Data<'_> {
    fn err(&self, message: impl Into<String>) -> MotionError {
        format_error(self.file, message)
    }

    /// The bytes of buffer view `view`, checked to lie inside its buffer.
    fn view_bytes(&self, view: &gltf::buffer::View<'_>) -> Result<&[u8], MotionError> {
        let b = view.buffer().index();
        let declared = view.buffer().length();
        let (start, length) = (view.offset(), view.length());
        let slice = start
            .checked_add(length)
            .filter(|end| *end <= declared)
            .and_then(|end| self.buffers.get(b)?.get(start..end));
        slice.ok_or_else(|| {
            self.err(format!(
                "buffer view {} (byteOffset {start}, byteLength {length}) extends beyond buffer {b} \
                 (byteLength {declared})",
                view.index()
            ))
        })
    }

    /// The bytes `count` elements of `layout` occupy in `view` from `offset`, and the stride between them.
    fn element_bytes(
        &self,
        what: &str,
        view: &gltf::buffer::View<'_>,
        offset: usize,
        count: usize,
        element_size: usize,
    ) -> Result<(&[u8], usize), MotionError> {
        let bytes = self.view_bytes(view)?;
        let stride = view.stride().unwrap_or(element_size);
        if stride < element_size {
            return Err(self.err(format!(
                "{what}: buffer view {} has byteStride {stride}, less than the element size {element_size}",
                view.index()
            )));
        }
        if count == 0 {
            return Ok((&[], stride));
        }
        let needed = stride
            .checked_mul(count - 1)
            .and_then(|n| n.checked_add(element_size))
            .and_then(|n| n.checked_add(offset));
        match needed.and_then(|end| bytes.get(offset..end)) {
            Some(slice) => Ok((slice, stride)),
            None => Err(self.err(format!(
                "{what}: {count} elements of {element_size} bytes (stride {stride}) from byteOffset \
                 {offset} need {} bytes, but buffer view {} has byteLength {}",
                needed.map_or_else(|| "more than 2^64".to_owned(), |n| n.to_string()),
                view.index(),
                bytes.len()
            ))),
        }
    }

    /// Checks every buffer view and accessor (with its sparse storage) before any is read.
    fn check_layout(&self) -> Result<(), MotionError> {
        for view in self.doc.views() {
            self.view_bytes(&view)?;
        }
        for accessor in self.doc.accessors() {
            self.accessor_layout(&accessor)?;
        }
        Ok(())
    }

    /// Checks where an accessor's data lie; returns its element layout.
    fn accessor_layout(&self, accessor: &gltf::Accessor<'_>) -> Result<ElementLayout, MotionError> {
        let i = accessor.index();
        let layout = ElementLayout::new(accessor.data_type(), accessor.dimensions());
        let count = accessor.count();
        if let Some(view) = accessor.view() {
            self.element_bytes(
                &format!("accessor {i}"),
                &view,
                accessor.offset(),
                count,
                layout.size,
            )?;
        }
        if let Some(sparse) = accessor.sparse() {
            let n = sparse.count();
            if n > count {
                return Err(self.err(format!(
                    "accessor {i}: {n} sparse values for {count} elements"
                )));
            }
            let indices = sparse.indices();
            self.element_bytes(
                &format!("accessor {i} sparse indices"),
                &indices.view(),
                indices.offset(),
                n,
                indices.index_type().size(),
            )?;
            let values = sparse.values();
            self.element_bytes(
                &format!("accessor {i} sparse values"),
                &values.view(),
                values.offset(),
                n,
                layout.size,
            )?;
        }
        Ok(layout)
    }

    /// Reads an accessor as `f64` components, element-major; `what` says what it is for in errors.
    ///
    /// Its type must be one of `dimensions`; normalised integers are mapped to [0, 1] or [-1, 1]; every
    /// value must be finite.
    fn read(
        &self,
        accessor: &gltf::Accessor<'_>,
        what: &str,
        dimensions: &[Dimensions],
    ) -> Result<(Vec<f64>, usize), MotionError> {
        let i = accessor.index();
        if !dimensions.contains(&accessor.dimensions()) {
            return Err(self.err(format!(
                "accessor {i} ({what}) has type {:?}, expected one of {dimensions:?}",
                accessor.dimensions()
            )));
        }
        let layout = self.accessor_layout(accessor)?;
        let (ty, normalized) = (accessor.data_type(), accessor.normalized());
        let count = accessor.count();
        let c = layout.components;
        let total = count.checked_mul(c).ok_or_else(|| {
            self.err(format!("accessor {i} ({what}): count {count} is too large"))
        })?;
        if accessor.view().is_none() && total > MAX_VIEWLESS_COMPONENTS {
            return Err(self.err(format!(
                "accessor {i} ({what}): count {count} without a buffer view is too large"
            )));
        }
        let broken = || self.err(format!("accessor {i} ({what}): data out of range"));
        let mut out = Vec::with_capacity(total);
        match accessor.view() {
            Some(view) => {
                let (bytes, stride) = self.element_bytes(
                    &format!("accessor {i}"),
                    &view,
                    accessor.offset(),
                    count,
                    layout.size,
                )?;
                for e in 0..count {
                    for k in 0..c {
                        out.push(
                            read_component(bytes, e * stride + layout.offset(k), ty, normalized)
                                .ok_or_else(broken)?,
                        );
                    }
                }
            }
            None => out.resize(total, 0.0),
        }
        if let Some(sparse) = accessor.sparse() {
            let n = sparse.count();
            let indices = sparse.indices();
            let index_type = match indices.index_type() {
                gltf::accessor::sparse::IndexType::U8 => DataType::U8,
                gltf::accessor::sparse::IndexType::U16 => DataType::U16,
                gltf::accessor::sparse::IndexType::U32 => DataType::U32,
            };
            let (index_bytes, index_stride) = self.element_bytes(
                &format!("accessor {i} sparse indices"),
                &indices.view(),
                indices.offset(),
                n,
                index_type.size(),
            )?;
            let values = sparse.values();
            let (value_bytes, value_stride) = self.element_bytes(
                &format!("accessor {i} sparse values"),
                &values.view(),
                values.offset(),
                n,
                layout.size,
            )?;
            for s in 0..n {
                let index = read_component(index_bytes, s * index_stride, index_type, false)
                    .ok_or_else(broken)? as usize;
                let target = out.get_mut(index * c..(index + 1) * c).ok_or_else(|| {
                    self.err(format!(
                        "accessor {i} ({what}): sparse index {index} is not below the count {count}"
                    ))
                })?;
                for (k, slot) in target.iter_mut().enumerate() {
                    *slot = read_component(
                        value_bytes,
                        s * value_stride + layout.offset(k),
                        ty,
                        normalized,
                    )
                    .ok_or_else(broken)?;
                }
            }
        }
        if let Some(bad) = out.iter().position(|v| !v.is_finite()) {
            return Err(self.err(format!(
                "accessor {i} ({what}): element {} is not finite",
                bad / c
            )));
        }
        Ok((out, c))
    }
}

// ---------------------------------------------------------------------------------------------------
// Node hierarchy and skeleton
// ---------------------------------------------------------------------------------------------------

/// A mesh primitive's name: the mesh's name (`mesh N` if it has none), with `/P` appended for primitive
/// `P` of a mesh with several primitives.
pub(super) fn primitive_name(mesh: &gltf::Mesh<'_>, primitive: &gltf::Primitive<'_>) -> String {
    let base = mesh
        .name()
        .filter(|n| !n.is_empty())
        .map_or_else(|| format!("mesh {}", mesh.index()), str::to_owned);
    if mesh.primitives().len() > 1 {
        format!("{base}/{}", primitive.index())
    } else {
        base
    }
}

pub(super) struct NodeInfo {
    name: String,
    parent: Option<usize>,
    children: Vec<usize>,
    rest: Trs,
    /// No children, mesh, skin or camera: a candidate end-site marker.
    bare: bool,
}

/// The skeleton's joints and how they map to nodes.
pub(super) struct Rig {
    /// Node of each joint (`None` for the synthetic root).
    joint_nodes: Vec<Option<usize>>,
    parents: Vec<Option<usize>>,
    names: Vec<String>,
    /// Non-joint nodes composed into each joint's local transform, top-down (for a tree root: all its
    /// ancestors; else the nodes between it and its parent joint).
    pre: Vec<Vec<usize>>,
    /// Node holding each joint's end site.
    end_sites: Vec<Option<usize>>,
    /// Joint of each node.
    node_joint: Vec<Option<usize>>,
}

/// Local joint transforms of one pose, after baking, with the uniform scale pushed into each joint's
/// children (`k[j]` multiplies the translations of `j`'s children).
pub(super) struct Pose {
    t: Vec<DVec3>,
    r: Vec<DQuat>,
    s: Vec<DVec3>,
    k: Vec<f64>,
}

pub(super) fn read_nodes(data: &Data<'_>) -> Result<Vec<NodeInfo>, MotionError> {
    let mut nodes = Vec::new();
    for node in data.doc.nodes() {
        let i = node.index();
        let (t, r, s) = node.transform().decomposed();
        let t = DVec3::from_array(t.map(f64::from));
        let s = DVec3::from_array(s.map(f64::from));
        let r = DQuat::from_array(r.map(f64::from));
        let len = r.length();
        if !(t.is_finite() && s.is_finite() && len.is_finite() && len > 1e-12) {
            return Err(data.err(format!(
                "node {i}: transform is not finite (or its rotation is zero)"
            )));
        }
        let children: Vec<usize> = node.children().map(|c| c.index()).collect();
        nodes.push(NodeInfo {
            name: node
                .name()
                .filter(|n| !n.is_empty())
                .map_or_else(|| format!("node {i}"), str::to_owned),
            parent: None,
            bare: children.is_empty()
                && node.mesh().is_none()
                && node.skin().is_none()
                && node.camera().is_none(),
            children,
            rest: Trs { t, r: r / len, s },
        });
    }
    for p in 0..nodes.len() {
        let children = nodes.get(p).map(|n| n.children.clone()).unwrap_or_default();
        for c in children {
            let Some(child) = nodes.get_mut(c) else {
                return Err(data.err(format!("node {p}: child {c} does not exist")));
            };
            if let Some(q) = child.parent {
                return Err(data.err(format!("node {c} is a child of both node {q} and node {p}")));
            }
            child.parent = Some(p);
        }
    }
    // A hierarchy where every node has at most one parent is a forest unless it has a cycle. Walk up
    // from each node until a node already known to lead to a root: linear in the node count.
    let mut state = vec![0u8; nodes.len()]; // 0 unknown, 1 on the current path, 2 leads to a root
    let mut path = Vec::new();
    for start in 0..nodes.len() {
        let mut n = Some(start);
        while let Some(i) = n {
            match state.get(i).copied() {
                Some(0) => {
                    if let Some(s) = state.get_mut(i) {
                        *s = 1;
                    }
                    path.push(i);
                    n = nodes.get(i).and_then(|x| x.parent);
                }
                Some(1) => {
                    return Err(
                        data.err(format!("the node hierarchy has a cycle through node {i}"))
                    );
                }
                _ => break,
            }
        }
        for i in path.drain(..) {
            if let Some(s) = state.get_mut(i) {
                *s = 2;
            }
        }
    }
    Ok(nodes)
}

pub(super) fn build_rig(
    data: &Data<'_>,
    nodes: &[NodeInfo],
    skin: &gltf::Skin<'_>,
) -> Result<Rig, MotionError> {
    let s = skin.index();
    let skin_joints: Vec<usize> = skin.joints().map(|n| n.index()).collect();
    if skin_joints.is_empty() {
        return Err(data.err(format!("skin {s} has no joints")));
    }
    let mut in_skin: Vec<Option<usize>> = vec![None; nodes.len()];
    for (k, &n) in skin_joints.iter().enumerate() {
        let slot = in_skin.get_mut(n).ok_or_else(|| {
            data.err(format!(
                "skin {s}: joint {k} is node {n}, which does not exist"
            ))
        })?;
        if slot.is_some() {
            return Err(data.err(format!("skin {s} lists node {n} twice")));
        }
        *slot = Some(k);
    }
    // Parent joint (index in the skin) and the non-joint nodes between, for each skin joint.
    let mut skin_parent: Vec<Option<usize>> = Vec::with_capacity(skin_joints.len());
    let mut skin_pre: Vec<Vec<usize>> = Vec::with_capacity(skin_joints.len());
    for &n in &skin_joints {
        let mut path = Vec::new();
        let mut parent = None;
        let mut cur = nodes.get(n).and_then(|x| x.parent);
        while let Some(p) = cur {
            if let Some(k) = in_skin.get(p).copied().flatten() {
                parent = Some(k);
                break;
            }
            path.push(p);
            cur = nodes.get(p).and_then(|x| x.parent);
        }
        path.reverse();
        skin_parent.push(parent);
        skin_pre.push(path);
    }
    // Our order: the skin's if parents precede children there, else depth-first.
    let in_order = skin_parent
        .iter()
        .enumerate()
        .all(|(k, p)| p.is_none_or(|p| p < k));
    let order: Vec<usize> = if in_order {
        (0..skin_joints.len()).collect()
    } else {
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); skin_joints.len()];
        let mut roots = Vec::new();
        for (k, p) in skin_parent.iter().enumerate() {
            match p.and_then(|p| children.get_mut(p)) {
                Some(list) => list.push(k),
                None => roots.push(k),
            }
        }
        let mut order = Vec::with_capacity(skin_joints.len());
        let mut stack: Vec<usize> = roots.into_iter().rev().collect();
        while let Some(k) = stack.pop() {
            order.push(k);
            if let Some(list) = children.get(k) {
                stack.extend(list.iter().rev());
            }
        }
        order
    };
    let roots = skin_parent.iter().filter(|p| p.is_none()).count();
    let synthetic = usize::from(roots > 1);
    let mut rig = Rig {
        joint_nodes: Vec::new(),
        parents: Vec::new(),
        names: Vec::new(),
        pre: Vec::new(),
        end_sites: Vec::new(),
        node_joint: vec![None; nodes.len()],
    };
    if synthetic == 1 {
        let taken = skin_joints.iter().any(|&n| {
            nodes
                .get(n)
                .is_some_and(|x| x.name.eq_ignore_ascii_case(SYNTHETIC_ROOT_NAME))
        });
        rig.joint_nodes.push(None);
        rig.parents.push(None);
        rig.names.push(if taken {
            format!("troupe_{SYNTHETIC_ROOT_NAME}")
        } else {
            SYNTHETIC_ROOT_NAME.to_owned()
        });
        rig.pre.push(Vec::new());
        rig.end_sites.push(None);
    }
    let mut our_index = vec![0usize; skin_joints.len()];
    for (j, &k) in order.iter().enumerate() {
        if let Some(slot) = our_index.get_mut(k) {
            *slot = j + synthetic;
        }
    }
    for &k in &order {
        let n = skin_joints.get(k).copied().unwrap_or_default();
        let node = nodes
            .get(n)
            .ok_or_else(|| data.err(format!("skin {s}: node {n} does not exist")))?;
        let parent = match skin_parent.get(k).copied().flatten() {
            Some(p) => our_index.get(p).copied(),
            None if synthetic == 1 => Some(0),
            None => None,
        };
        rig.joint_nodes.push(Some(n));
        rig.parents.push(parent);
        rig.names.push(node.name.clone());
        rig.pre.push(skin_pre.get(k).cloned().unwrap_or_default());
        rig.end_sites.push(node.children.iter().copied().find(|&c| {
            in_skin.get(c).is_some_and(Option::is_none) && nodes.get(c).is_some_and(|x| x.bare)
        }));
        if let Some(slot) = rig.node_joint.get_mut(n) {
            *slot = Some(rig.joint_nodes.len() - 1);
        }
    }
    Ok(rig)
}

impl Rig {
    fn joint_count(&self) -> usize {
        self.joint_nodes.len()
    }

    /// Nodes whose transforms matter to the skeleton (joints and the nodes baked into them).
    fn relevant_nodes(&self, node_count: usize) -> Vec<bool> {
        let mut relevant = vec![false; node_count];
        for n in self
            .joint_nodes
            .iter()
            .flatten()
            .chain(self.pre.iter().flatten())
        {
            if let Some(slot) = relevant.get_mut(*n) {
                *slot = true;
            }
        }
        relevant
    }

    /// Evaluates local joint transforms given each node's local transform; sets `*nonuniform` when a
    /// baked-in node had a non-uniform (or mirroring) scale.
    fn evaluate(&self, trs: &dyn Fn(usize) -> Trs, nonuniform: &mut bool) -> Pose {
        let n = self.joint_count();
        let mut pose = Pose {
            t: Vec::with_capacity(n),
            r: Vec::with_capacity(n),
            s: Vec::with_capacity(n),
            k: Vec::with_capacity(n),
        };
        for (j, node) in self.joint_nodes.iter().enumerate() {
            let k_parent = self
                .parents
                .get(j)
                .copied()
                .flatten()
                .and_then(|p| pose.k.get(p).copied())
                .unwrap_or(1.0);
            let Some(node) = *node else {
                pose.t.push(DVec3::ZERO);
                pose.r.push(DQuat::IDENTITY);
                pose.s.push(DVec3::ONE);
                pose.k.push(1.0);
                continue;
            };
            let own = trs(node);
            let pre = self.pre.get(j).map_or(&[][..], Vec::as_slice);
            let (t, r, u) = if pre.is_empty() {
                (own.t, own.r, 1.0)
            } else {
                let m = pre
                    .iter()
                    .fold(DAffine3::IDENTITY, |m, &p| m * trs(p).affine());
                let (sp, rp, tp) = m.to_scale_rotation_translation();
                let u = (sp.x * sp.y * sp.z).abs().cbrt();
                if (sp - DVec3::splat(u)).abs().max_element() > 1e-4 * u.max(1e-12) {
                    *nonuniform = true;
                }
                (tp + rp * (own.t * u), (rp * own.r).normalize(), u)
            };
            pose.t.push(t * k_parent);
            pose.r.push(r);
            pose.s.push(own.s);
            pose.k.push(k_parent * u);
        }
        pose
    }
}

// ---------------------------------------------------------------------------------------------------
// Animation tracks
// ---------------------------------------------------------------------------------------------------

/// One sampler decoded: key times and values (for CUBICSPLINE: in-tangent, value, out-tangent per key).
#[derive(Clone, Debug)]
pub(super) struct Track {
    times: Vec<f64>,
    values: Vec<f64>,
    width: usize,
    interpolation: Interpolation,
    rotation: bool,
}

impl Track {
    fn element(&self, i: usize) -> [f64; 4] {
        let mut out = [0.0, 0.0, 0.0, 1.0];
        if let Some(v) = self.values.get(i * self.width..(i + 1) * self.width) {
            for (o, x) in out.iter_mut().zip(v) {
                *o = *x;
            }
        }
        out
    }

    fn cubic(&self) -> bool {
        self.interpolation == Interpolation::CubicSpline
    }

    fn value(&self, k: usize) -> [f64; 4] {
        if self.cubic() {
            self.element(3 * k + 1)
        } else {
            self.element(k)
        }
    }

    /// Value at time `t` (held before the first and after the last key).
    fn sample(&self, t: f64) -> [f64; 4] {
        let n = self.times.len();
        let first = self.times.first().copied().unwrap_or(0.0);
        let last = self.times.last().copied().unwrap_or(0.0);
        if n < 2 || t <= first {
            return self.value(0);
        }
        if t >= last {
            return self.value(n - 1);
        }
        let k = self
            .times
            .partition_point(|&x| x <= t)
            .saturating_sub(1)
            .min(n - 2);
        let (t0, t1) = (
            self.times.get(k).copied().unwrap_or(first),
            self.times.get(k + 1).copied().unwrap_or(last),
        );
        let dt = t1 - t0;
        if dt <= 0.0 {
            return self.value(k + 1);
        }
        let s = ((t - t0) / dt).clamp(0.0, 1.0);
        let (a, b) = (self.value(k), self.value(k + 1));
        match self.interpolation {
            Interpolation::Step => a,
            Interpolation::Linear if self.rotation => {
                slerp_short(DQuat::from_array(a), DQuat::from_array(b), s).to_array()
            }
            Interpolation::Linear => {
                let mut out = a;
                for (o, y) in out.iter_mut().zip(b) {
                    *o += (y - *o) * s;
                }
                out
            }
            Interpolation::CubicSpline => {
                let out_tangent = self.element(3 * k + 2);
                let in_tangent = self.element(3 * (k + 1));
                let (s2, s3) = (s * s, s * s * s);
                let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
                let h10 = s3 - 2.0 * s2 + s;
                let h01 = -2.0 * s3 + 3.0 * s2;
                let h11 = s3 - s2;
                let mut out = [0.0; 4];
                for (c, o) in out.iter_mut().enumerate() {
                    *o = h00 * a[c]
                        + h10 * dt * out_tangent[c]
                        + h01 * b[c]
                        + h11 * dt * in_tangent[c];
                }
                if !self.rotation {
                    out[3] = 1.0;
                }
                out
            }
        }
    }
}

/// The tracks of one animation that move nodes of the skeleton: translation, rotation, scale per node.
#[derive(Default)]
pub(super) struct AnimationTracks {
    nodes: BTreeMap<usize, [Option<Track>; 3]>,
}

impl AnimationTracks {
    fn trs(&self, node: usize, rest: Trs, t: f64) -> Trs {
        let Some([tt, tr, ts]) = self.nodes.get(&node) else {
            return rest;
        };
        let mut out = rest;
        if let Some(track) = tt {
            let v = track.sample(t);
            out.t = DVec3::new(v[0], v[1], v[2]);
        }
        if let Some(track) = tr {
            let q = DQuat::from_array(track.sample(t));
            let len = q.length();
            if len.is_finite() && len > 1e-12 {
                out.r = q / len;
            }
        }
        if let Some(track) = ts {
            let v = track.sample(t);
            out.s = DVec3::new(v[0], v[1], v[2]);
        }
        out
    }

    fn time_range(&self) -> Option<(f64, f64)> {
        let mut range: Option<(f64, f64)> = None;
        for track in self.nodes.values().flatten().flatten() {
            if let (Some(&a), Some(&b)) = (track.times.first(), track.times.last()) {
                range = Some(range.map_or((a, b), |(lo, hi)| (lo.min(a), hi.max(b))));
            }
        }
        range
    }
}

// ---------------------------------------------------------------------------------------------------
// The importer
// ---------------------------------------------------------------------------------------------------

pub(super) struct Importer<'d, 'a> {
    data: &'d Data<'a>,
    fps: f64,
    skin: gltf::Skin<'a>,
    nodes: Vec<NodeInfo>,
    rig: Rig,
    notes: Vec<String>,
}

impl<'d, 'a> Importer<'d, 'a> {
    fn new(data: &'d Data<'a>, options: &GltfOptions) -> Result<Self, MotionError> {
        let skin_count = data.doc.skins().len();
        let wanted = options.skin.unwrap_or(0);
        let Some(skin) = data.doc.skins().nth(wanted) else {
            return Err(data.err(if skin_count == 0 {
                "no skin: a character needs a skinned skeleton".to_owned()
            } else {
                format!("skin {wanted} asked for, but the file has {skin_count} skins")
            }));
        };
        let nodes = read_nodes(data)?;
        let rig = build_rig(data, &nodes, &skin)?;
        inverse_binds(data, &skin)?;
        if rig.joint_count() > usize::from(u16::MAX) + 1 {
            return Err(data.err(format!(
                "skin {}: {} joints are more than 16-bit joint indices can name",
                skin.index(),
                rig.joint_count()
            )));
        }
        Ok(Self {
            data,
            fps: options.fps,
            skin,
            nodes,
            rig,
            notes: Vec::new(),
        })
    }

    fn rest(&self, n: usize) -> Trs {
        self.nodes.get(n).map_or(
            Trs {
                t: DVec3::ZERO,
                r: DQuat::IDENTITY,
                s: DVec3::ONE,
            },
            |x| x.rest,
        )
    }

    fn run(mut self) -> Result<GltfImport, MotionError> {
        let file = self.data.file;
        let mut nonuniform = false;
        let rest = self.rig.evaluate(&|n| self.rest(n), &mut nonuniform);
        let end_sites: Vec<Option<DVec3>> = self
            .rig
            .end_sites
            .iter()
            .zip(&rest.k)
            .map(|(e, k)| e.map(|n| self.rest(n).t * *k))
            .collect();
        let skeleton = Skeleton::new(
            self.rig.names.clone(),
            self.rig.parents.clone(),
            rest.t.clone(),
            end_sites,
        )
        .map_err(|e| self.data.err(format!("skin {}: {e}", self.skin.index())))?;
        let rest_pose = self.make_clip(
            rest.t.clone(),
            rest.r.clone(),
            rest.s.clone(),
            "the rest pose",
        )?;

        let mut clips = Vec::new();
        let animations: Vec<gltf::Animation<'a>> = self.data.doc.animations().collect();
        for animation in &animations {
            clips.extend(self.read_animation(animation, &mut nonuniform)?);
        }
        let (meshes, rigid_meshes) = self.read_meshes(&skeleton, &rest_pose, &rest.k)?;
        if nonuniform {
            self.notes.push(
                "a node baked into a joint has a non-uniform or mirroring scale: it was approximated by \
                 a uniform one"
                    .into(),
            );
        }
        let name = self
            .skin
            .name()
            .filter(|n| !n.is_empty())
            .map(str::to_owned)
            .or_else(|| {
                Path::new(file)
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
            })
            .unwrap_or_else(|| "character".to_owned());
        Ok(GltfImport {
            name,
            skeleton,
            rest_pose,
            clips,
            meshes,
            rigid_meshes,
            materials: GltfMaterials::default(),
            joint_nodes: self.rig.joint_nodes.clone(),
            skin_index: self.skin.index(),
            skin_count: self.data.doc.skins().len(),
            notes: self.notes,
        })
    }

    fn make_clip(
        &self,
        t: Vec<DVec3>,
        r: Vec<DQuat>,
        s: Vec<DVec3>,
        what: &str,
    ) -> Result<Clip, MotionError> {
        let scaled = s
            .iter()
            .any(|v| (*v - DVec3::ONE).abs().max_element() > SCALE_TOLERANCE);
        let mut clip = Clip::new(
            1.0 / self.fps,
            self.rig.joint_count(),
            t,
            r,
            scaled.then_some(s),
        )
        .map_err(|e| self.data.err(format!("{what}: {e}")))?;
        clip.make_rotations_continuous();
        Ok(clip)
    }

    fn read_track(
        &self,
        animation: usize,
        channel: usize,
        sampler: &gltf::animation::Sampler<'_>,
        property: Property,
    ) -> Result<Track, MotionError> {
        let what = format!("animation {animation} channel {channel} input");
        let (times, _) = self
            .data
            .read(&sampler.input(), &what, &[Dimensions::Scalar])?;
        if times.is_empty() {
            return Err(self.data.err(format!(
                "accessor {} ({what}) has no keys",
                sampler.input().index()
            )));
        }
        if let Some(k) = times.windows(2).position(|w| w[1] < w[0]) {
            return Err(self.data.err(format!(
                "accessor {} ({what}): key times decrease at key {}",
                sampler.input().index(),
                k + 1
            )));
        }
        let rotation = property == Property::Rotation;
        let (dims, width) = if rotation {
            (Dimensions::Vec4, 4)
        } else {
            (Dimensions::Vec3, 3)
        };
        let what = format!("animation {animation} channel {channel} output");
        let output = sampler.output();
        let (values, _) = self.data.read(&output, &what, &[dims])?;
        let interpolation = sampler.interpolation();
        let per_key = if interpolation == Interpolation::CubicSpline {
            3
        } else {
            1
        };
        let expected = times.len() * per_key;
        if values.len() != expected * width {
            return Err(self.data.err(format!(
                "accessor {} ({what}) has {} elements, but {} {:?} keys need {expected}",
                output.index(),
                values.len() / width,
                times.len(),
                interpolation
            )));
        }
        let track = Track {
            times,
            values,
            width,
            interpolation,
            rotation,
        };
        if rotation
            && let Some(k) =
                (0..track.times.len()).find(|&k| DQuat::from_array(track.value(k)).length() < 1e-12)
        {
            return Err(self.data.err(format!(
                "accessor {} ({what}): rotation key {k} is a zero quaternion",
                output.index()
            )));
        }
        Ok(track)
    }

    fn read_animation(
        &mut self,
        animation: &gltf::Animation<'_>,
        nonuniform: &mut bool,
    ) -> Result<Option<(String, Clip)>, MotionError> {
        let a = animation.index();
        let name = animation
            .name()
            .filter(|n| !n.is_empty())
            .map_or_else(|| format!("animation {a}"), str::to_owned);
        let relevant = self.rig.relevant_nodes(self.nodes.len());
        let mut tracks = AnimationTracks::default();
        let mut weights = 0usize;
        let mut duplicates = 0usize;
        for (c, channel) in animation.channels().enumerate() {
            let target = channel.target();
            let node = target.node().index();
            let property = target.property();
            let slot = match property {
                Property::Translation => 0,
                Property::Rotation => 1,
                Property::Scale => 2,
                Property::MorphTargetWeights => {
                    weights += 1;
                    continue;
                }
            };
            if !relevant.get(node).copied().unwrap_or(false) {
                continue;
            }
            let track = self.read_track(a, c, &channel.sampler(), property)?;
            let entry = tracks.nodes.entry(node).or_default();
            match entry.get_mut(slot) {
                Some(s @ None) => *s = Some(track),
                _ => duplicates += 1,
            }
        }
        if weights > 0 {
            self.notes.push(format!(
                "animation \"{name}\": {weights} morph target weight channels ignored"
            ));
        }
        if duplicates > 0 {
            self.notes.push(format!(
                "animation \"{name}\": {duplicates} channels target a property already animated; the first was used"
            ));
        }
        let joints = self.rig.joint_count();
        let Some((start, end)) = tracks.time_range() else {
            self.notes.push(format!(
                "animation \"{name}\" moves no joint of the skeleton: skipped"
            ));
            return Ok(None);
        };
        let x = (end - start) * self.fps;
        let steps = if (x - x.round()).abs() < 1e-2 {
            x.round()
        } else {
            x.floor()
        };
        if !(steps.is_finite() && steps < MAX_FRAMES as f64) {
            return Err(self.data.err(format!(
                "animation {a} (\"{name}\") spans {start} s to {end} s: too long to sample at {} fps",
                self.fps
            )));
        }
        let frames = steps as usize + 1;
        if frames.saturating_mul(joints) > MAX_SAMPLES.min(crate::body::clip::max_transforms()) {
            return Err(self.data.err(format!(
                "animation {a} (\"{name}\"): {frames} frames of {joints} joints are too many to sample (TROUPE_MAX_TRANSFORMS raises the limit)"
            )));
        }
        let (mut t, mut r, mut s) = (
            Vec::with_capacity(frames * joints),
            Vec::with_capacity(frames * joints),
            Vec::with_capacity(frames * joints),
        );
        for f in 0..frames {
            let time = (start + f as f64 / self.fps).min(end);
            let pose = self
                .rig
                .evaluate(&|n| tracks.trs(n, self.rest(n), time), nonuniform);
            t.extend(pose.t);
            r.extend(pose.r);
            s.extend(pose.s);
        }
        let clip = self.make_clip(t, r, s, &format!("animation {a} (\"{name}\")"))?;
        Ok(Some((name, clip)))
    }

    fn node_world(&self, node: usize) -> DAffine3 {
        let mut m = DAffine3::IDENTITY;
        let mut cur = Some(node);
        let mut guard = 0;
        while let Some(n) = cur {
            m = self.rest(n).affine() * m;
            cur = self.nodes.get(n).and_then(|x| x.parent);
            guard += 1;
            if guard > self.nodes.len() {
                break;
            }
        }
        m
    }

    fn read_meshes(
        &mut self,
        skeleton: &Skeleton,
        rest_pose: &Clip,
        k: &[f64],
    ) -> Result<(Vec<SkinnedMesh>, Vec<SkinnedMesh>), MotionError> {
        let mut rest_world = Vec::new();
        rest_pose.world_transforms(skeleton, 0, &mut rest_world);
        let default_ibm: Vec<DMat4> = rest_world
            .iter()
            .map(|w| DMat4::from(*w).inverse())
            .collect();
        let mut meshes = Vec::new();
        let doc_nodes: Vec<gltf::Node<'a>> = self.data.doc.nodes().collect();
        for node in &doc_nodes {
            let (Some(mesh), Some(skin)) = (node.mesh(), node.skin()) else {
                continue;
            };
            let map: Vec<Option<usize>> = skin
                .joints()
                .map(|j| self.rig.node_joint.get(j.index()).copied().flatten())
                .collect();
            let inside = map.iter().filter(|m| m.is_some()).count();
            if inside == 0 {
                continue;
            }
            if inside < map.len() {
                self.notes.push(format!(
                    "node {} (\"{}\"): skin {} has joints outside skin {}: its mesh was skipped",
                    node.index(),
                    self.nodes.get(node.index()).map_or("", |n| n.name.as_str()),
                    skin.index(),
                    self.skin.index()
                ));
                continue;
            }
            let map: Vec<usize> = map.into_iter().flatten().collect();
            let mut inverse_bind = default_ibm.clone();
            // Missing inverse bind matrices are identities (glTF 2.0, 5.28).
            let matrices = inverse_binds(self.data, &skin)?;
            for (i, &j) in map.iter().enumerate() {
                let file_ibm = matrices
                    .as_ref()
                    .and_then(|m| m.get(i))
                    .map_or(DMat4::IDENTITY, DMat4::from_cols_array);
                let scale = k.get(j).copied().unwrap_or(1.0);
                if let Some(slot) = inverse_bind.get_mut(j) {
                    *slot = DMat4::from_scale(DVec3::splat(scale)) * file_ibm;
                }
            }
            let world_from_node = DMat4::from(self.node_world(node.index()));
            for primitive in mesh.primitives() {
                let name = primitive_name(&mesh, &primitive);
                if let Some(m) = self.read_primitive(
                    &primitive,
                    &name,
                    mesh.index(),
                    &map,
                    skeleton.joint_count(),
                    None,
                )? {
                    meshes.push(SkinnedMesh {
                        inverse_bind: inverse_bind.clone(),
                        world_from_node,
                        ..m
                    });
                }
            }
        }
        // Meshes that are not skinned but hang under a joint node move rigidly with that joint
        // (`RobotExpressive.glb` builds its body this way): weight 1 on the joint, and an inverse bind
        // that puts the mesh where the file has it at rest.
        let mut rigid_meshes = Vec::new();
        for node in &doc_nodes {
            let (Some(mesh), None) = (node.mesh(), node.skin()) else {
                continue;
            };
            let mut cur = Some(node.index());
            let mut joint = None;
            let mut guard = 0;
            while let Some(n) = cur {
                if let Some(&Some(j)) = self.rig.node_joint.get(n) {
                    joint = Some(j);
                    break;
                }
                cur = self.nodes.get(n).and_then(|x| x.parent);
                guard += 1;
                if guard > self.nodes.len() {
                    break;
                }
            }
            let Some(j) = joint.filter(|&j| j < rest_world.len()) else {
                continue;
            };
            let world_from_node = DMat4::from(self.node_world(node.index()));
            let mut inverse_bind = default_ibm.clone();
            inverse_bind[j] = DMat4::from(rest_world[j]).inverse() * world_from_node;
            for primitive in mesh.primitives() {
                let name = primitive_name(&mesh, &primitive);
                if let Some(m) = self.read_primitive(
                    &primitive,
                    &name,
                    mesh.index(),
                    &[],
                    skeleton.joint_count(),
                    Some(j),
                )? {
                    rigid_meshes.push(SkinnedMesh {
                        inverse_bind: inverse_bind.clone(),
                        world_from_node,
                        ..m
                    });
                }
            }
        }
        Ok((meshes, rigid_meshes))
    }

    /// Reads one triangle primitive; `rigid` binds every vertex to that skeleton joint (a mesh that is a
    /// child of a joint node, not skinned) instead of reading `JOINTS_0`/`WEIGHTS_0`.
    fn read_primitive(
        &mut self,
        primitive: &gltf::Primitive<'_>,
        name: &str,
        mesh: usize,
        joint_map: &[usize],
        joint_count: usize,
        rigid: Option<usize>,
    ) -> Result<Option<SkinnedMesh>, MotionError> {
        let p = primitive.index();
        let here = format!("mesh {mesh} primitive {p}");
        if primitive.mode() != gltf::mesh::Mode::Triangles {
            self.notes.push(format!(
                "{here} (\"{name}\"): mode {:?} is not a triangle list: skipped",
                primitive.mode()
            ));
            return Ok(None);
        }
        let get = |s: gltf::Semantic| primitive.get(&s);
        let influences = match rigid {
            Some(_) => None,
            None => Some((
                get(gltf::Semantic::Joints(0)),
                get(gltf::Semantic::Weights(0)),
            )),
        };
        let (pos, skin_attributes) = match (get(gltf::Semantic::Positions), influences) {
            (Some(pos), None) => (pos, None),
            (Some(pos), Some((Some(j), Some(w)))) => (pos, Some((j, w))),
            _ => {
                self.notes.push(format!(
                    "{here} (\"{name}\") lacks POSITION, JOINTS_0 or WEIGHTS_0: skipped"
                ));
                return Ok(None);
            }
        };
        let (positions, _) =
            self.data
                .read(&pos, &format!("POSITION of {here}"), &[Dimensions::Vec3])?;
        let n = positions.len() / 3;
        let counted = |acc: &gltf::Accessor<'_>, what: &str| -> Result<(), MotionError> {
            if acc.count() == n {
                Ok(())
            } else {
                Err(self.data.err(format!(
                    "accessor {} ({what} of {here}) has {} elements, POSITION has {n}",
                    acc.index(),
                    acc.count()
                )))
            }
        };
        let (mut j_raw, mut w_raw) = (Vec::new(), Vec::new());
        let (mut joints_index, mut weights_index) = (0, 0);
        if let Some((joints, weights)) = &skin_attributes {
            counted(joints, "JOINTS_0")?;
            counted(weights, "WEIGHTS_0")?;
            j_raw = self
                .data
                .read(joints, &format!("JOINTS_0 of {here}"), &[Dimensions::Vec4])?
                .0;
            w_raw = self
                .data
                .read(
                    weights,
                    &format!("WEIGHTS_0 of {here}"),
                    &[Dimensions::Vec4],
                )?
                .0;
            (joints_index, weights_index) = (joints.index(), weights.index());
        }
        let normals = match get(gltf::Semantic::Normals) {
            Some(acc) => {
                counted(&acc, "NORMAL")?;
                Some(
                    self.data
                        .read(&acc, &format!("NORMAL of {here}"), &[Dimensions::Vec3])?
                        .0,
                )
            }
            None => None,
        };
        let mut tex_coords = Vec::new();
        for set in 0..MAX_TEX_COORD_SETS as u32 {
            let Some(acc) = get(gltf::Semantic::TexCoords(set)) else {
                break;
            };
            let what = format!("TEXCOORD_{set}");
            counted(&acc, &what)?;
            let (raw, _) =
                self.data
                    .read(&acc, &format!("{what} of {here}"), &[Dimensions::Vec2])?;
            if !raw.iter().all(|v| v.is_finite() && v.abs() < 1e30) {
                return Err(self.data.err(format!(
                    "accessor {} ({what} of {here}): a value is not finite",
                    acc.index()
                )));
            }
            tex_coords.push(
                raw.chunks_exact(2)
                    .map(|c| [c[0] as f32, c[1] as f32])
                    .collect::<Vec<_>>(),
            );
        }
        let material = primitive.material().index();
        let indices: Vec<u32> = if let Some(acc) = primitive.indices() {
            let what = format!("indices of {here}");
            let (raw, _) = self.data.read(&acc, &what, &[Dimensions::Scalar])?;
            if !raw.len().is_multiple_of(3) {
                return Err(self.data.err(format!(
                    "accessor {} ({what}): {} indices are not a whole number of triangles",
                    acc.index(),
                    raw.len()
                )));
            }
            let mut out = Vec::with_capacity(raw.len());
            for (i, v) in raw.iter().enumerate() {
                if *v < 0.0 || *v >= n as f64 || v.fract() != 0.0 {
                    return Err(self.data.err(format!(
                        "accessor {} ({what}): index {i} is {v}, but there are {n} vertices",
                        acc.index()
                    )));
                }
                out.push(*v as u32);
            }
            out
        } else {
            if !n.is_multiple_of(3) || u32::try_from(n).is_err() {
                return Err(self.data.err(format!(
                    "{here}: {n} unindexed vertices are not a whole number of triangles"
                )));
            }
            (0..n as u32).collect()
        };
        let mut out_joints = Vec::with_capacity(n);
        let mut out_weights = Vec::with_capacity(n);
        for v in 0..n {
            if let Some(j) = rigid.filter(|&j| j < joint_count) {
                out_joints.push([j as u16, 0, 0, 0]);
                out_weights.push([1.0, 0.0, 0.0, 0.0]);
                continue;
            }
            let js = j_raw.get(v * 4..v * 4 + 4).unwrap_or(&[0.0; 4]);
            let ws = w_raw.get(v * 4..v * 4 + 4).unwrap_or(&[0.0; 4]);
            let mut jo = [0u16; 4];
            let mut wo = [0.0f64; 4];
            for i in 0..4 {
                let (jv, wv) = (
                    js.get(i).copied().unwrap_or(0.0),
                    ws.get(i).copied().unwrap_or(0.0),
                );
                if wv < -1e-6 {
                    return Err(self.data.err(format!(
                        "accessor {weights_index} (WEIGHTS_0 of {here}): vertex {v} has a negative weight {wv}"
                    )));
                }
                if wv <= 0.0 {
                    continue;
                }
                let Some(&ours) = joint_map
                    .get(jv as usize)
                    .filter(|_| jv.fract() == 0.0 && jv >= 0.0)
                else {
                    return Err(self.data.err(format!(
                        "accessor {joints_index} (JOINTS_0 of {here}): vertex {v} uses joint {jv}, but the skin has {} joints",
                        joint_map.len()
                    )));
                };
                if ours >= joint_count {
                    return Err(self.data.err(format!("{here}: joint map out of range")));
                }
                jo[i] = ours as u16;
                wo[i] = wv;
            }
            let sum: f64 = wo.iter().sum();
            if sum > 0.0 {
                for w in &mut wo {
                    *w /= sum;
                }
            } else {
                wo = [1.0, 0.0, 0.0, 0.0];
                jo = [jo[0], 0, 0, 0];
            }
            out_joints.push(jo);
            out_weights.push(wo.map(|w| w as f32));
        }
        let positions: Vec<[f32; 3]> = positions
            .chunks_exact(3)
            .map(|c| [c[0] as f32, c[1] as f32, c[2] as f32])
            .collect();
        let normals = match normals {
            Some(raw) => raw
                .chunks_exact(3)
                .map(|c| unit_or_up(DVec3::new(c[0], c[1], c[2])))
                .collect(),
            None => compute_normals(&positions, &indices),
        };
        Ok(Some(SkinnedMesh {
            name: name.to_owned(),
            positions,
            normals,
            joints: out_joints,
            weights: out_weights,
            indices,
            inverse_bind: Vec::new(),
            world_from_node: DMat4::IDENTITY,
            tex_coords,
            material,
        }))
    }
}

/// The inverse bind matrices of a skin (column-major), checked to be `MAT4` and one per joint.
pub(super) fn inverse_binds(
    data: &Data<'_>,
    skin: &gltf::Skin<'_>,
) -> Result<Option<Vec<[f64; 16]>>, MotionError> {
    let Some(acc) = skin.inverse_bind_matrices() else {
        return Ok(None);
    };
    let what = format!("inverse bind matrices of skin {}", skin.index());
    let (m, _) = data.read(&acc, &what, &[Dimensions::Mat4])?;
    let joints = skin.joints().len();
    if m.len() < joints * 16 {
        return Err(data.err(format!(
            "accessor {} ({what}) has {} matrices for {joints} joints",
            acc.index(),
            m.len() / 16
        )));
    }
    Ok(Some(
        m.chunks_exact(16)
            .map(|c| {
                let mut cols = [0.0; 16];
                cols.copy_from_slice(c);
                cols
            })
            .collect(),
    ))
}

// ---------------------------------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------------------------------
