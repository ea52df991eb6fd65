//! glTF 2.0 reading (`.gltf` and `.glb`) and GLB writing: skinned characters, their animations and meshes.
//!
//! The [`gltf`] crate parses and validates the JSON (references between objects, enumerations); every
//! byte range is then checked here before it is read (buffer views inside their buffers, accessors inside
//! their buffer views, sparse indices inside the accessor), so a corrupt file is an `Err` naming the file
//! and the buffer, buffer view, accessor, node, skin or animation at fault, never a panic. Buffers come
//! from the GLB `BIN` chunk, `data:` URIs (base64) or files relative to the `.gltf`; images are never
//! decoded.
//!
//! # Reading: conventions
//! - **Skeleton.** The joints of one skin ([`GltfOptions::skin`], the first by default) become the
//!   skeleton. A joint's parent is its nearest ancestor node that is also a joint of the skin. Joints keep
//!   the skin's order when parents already precede children there, else they are put in depth-first order.
//!   If the skin's joints form several trees, a synthetic root joint (called `root`, at the origin) is
//!   added as joint 0 and the trees hang under it.
//! - **Ancestors are baked in.** glTF is Y-up and in metres, but the skeleton often sits under non-joint
//!   nodes (`CesiumMan.glb` has a `Z_UP` node turning Z-up data Y-up; `RobotExpressive.glb` has an
//!   armature scaled by 100). The transform of every non-joint node between a joint and its parent joint
//!   (for a tree root: all its ancestors) is composed into that joint's local transform, so that world
//!   positions computed by [`Clip::world_positions`] are the file's world positions. A uniform scale on
//!   such nodes is pushed down into the translations of every joint below instead of being kept as a scale
//!   (so offsets are in metres); a non-uniform one is approximated by its geometric mean, with a note in
//!   [`GltfImport::notes`]. The joints' own scales are kept.
//! - **Rest pose.** Skeleton offsets are the joints' node translations (after baking). The nodes' rest
//!   rotations and scales, which a [`Skeleton`] does not hold, are in [`GltfImport::rest_pose`], a
//!   one-frame clip. A non-joint, childless, mesh-less child node of a joint (such as `FootL_end`) becomes
//!   that joint's end site.
//! - **Animations.** Every animation becomes a named clip (its name, or `animation N` for the N-th,
//!   0-based), sampled at [`GltfOptions::fps`] from the first to the last key time of its channels that
//!   move the skeleton (frame `f` is at `start + f / fps`; the last frame is the last one not after the
//!   last key); an animation with no such channel is not this skeleton's and is skipped (with a note), so
//!   that reading one character of a multi-character file gives that character's clips only. Channels on translation, rotation and scale of joint nodes (and of the non-joint nodes
//!   baked into joints) are used; STEP, LINEAR (shortest-path slerp for rotations) and CUBICSPLINE (cubic
//!   Hermite with tangents multiplied by the key interval, as the glTF specification says) interpolation
//!   are supported, and values before the first or after the last key hold. Joints an animation does not
//!   move keep their node's rest transform. A clip has scales only if some scale differs from 1 by more
//!   than [`SCALE_TOLERANCE`]. **Morph target weights are ignored**: channels on `weights` are skipped (a
//!   note says how many), and so are textures, materials and cameras.
//! - **Meshes.** Every triangle primitive of every node skinned with a skin whose joints are all in the
//!   skeleton becomes a [`SkinnedMesh`] (`RobotExpressive.glb` has four skins over the same 43 joints:
//!   each skin's joints are mapped to skeleton joints by node index). `JOINTS_0` are remapped to skeleton
//!   joint indices, `WEIGHTS_0` normalised to sum 1, normals normalised (computed when missing), and the
//!   inverse bind matrices given per skeleton joint and adjusted for the baked-in ancestors, so that
//!   [`SkinnedMesh::skinned_positions`] with the clip's world transforms gives the file's world-space
//!   vertices. Only the first set of joints and weights (4 influences) is read.
//!
//! # Writing
//! [`write_scene_glb`] writes any number of characters into one GLB: per character a root node named
//! after it, one node per joint (translation = skeleton offset, rotation and scale from the rest pose),
//! one node per end site, one skin per distinct set of inverse bind matrices (from the meshes, or the rest
//! pose's world transforms when there is no mesh), and the skinned mesh nodes at the scene root (glTF
//! ignores a skinned mesh node's transform, so it should not be under a joint). Clips of the same name in
//! several characters are merged into one glTF animation. Samplers are LINEAR with one key per frame
//! from time 0: translation for joints that move away from their rest offset, rotation for every joint,
//! scale when the clip has scales and they leave the rest scale. Buffer views are 4-byte aligned, vertex
//! and index views carry their `target`, animation and inverse-bind views none; input and `POSITION`
//! accessors carry `min`/`max`. The output passes the Khronos glTF validator (`tools/validate-gltf.mjs`)
//! with no error.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;

use glam::{DAffine3, DMat4, DQuat, DVec3, DVec4};
use gltf::accessor::{DataType, Dimensions};
use gltf::animation::{Interpolation, Property};
use serde_json::{Value, json};

use crate::body::clip::{Clip, slerp_short};
use crate::body::skeleton::Skeleton;
use crate::error::MotionError;

/// Frames per second at which animations are sampled unless [`GltfOptions::fps`] says otherwise.
pub const DEFAULT_FPS: f64 = 30.0;

/// A scale component further than this from 1 makes a clip carry scales.
pub const SCALE_TOLERANCE: f64 = 1e-5;

/// Radius used by [`mannequin_mesh`] when it is given a radius that is not a positive number (metres).
pub const DEFAULT_MANNEQUIN_RADIUS: f64 = 0.03;

/// Most frames one animation may be sampled into (an hour at 240 fps is 864 000).
pub const MAX_FRAMES: usize = 1_000_000;

/// Most joint transforms (frames × joints) one animation may be sampled into.
pub const MAX_SAMPLES: usize = 50_000_000;

/// Most components an accessor without a buffer view (all zeros, or sparse over zeros) may have; with a
/// buffer view the data themselves bound the count.
pub const MAX_VIEWLESS_COMPONENTS: usize = 1 << 24;

/// Name of the joint added above the skin's joints when they have several roots.
pub const SYNTHETIC_ROOT_NAME: &str = "root";

/// Options for [`read_file`] and [`read_slice`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GltfOptions {
    /// Frames per second at which every animation is sampled ([`DEFAULT_FPS`] by default).
    pub fps: f64,
    /// Index of the skin whose joints make the skeleton; `None` takes the first skin.
    pub skin: Option<usize>,
    /// Read buffer and image URIs that lead outside the model's folder (`../`, an absolute path, a
    /// symbolic link out of it). Off by default: a model from elsewhere reads only files beside it.
    pub allow_outside_uris: bool,
}

impl Default for GltfOptions {
    fn default() -> Self {
        Self {
            fps: DEFAULT_FPS,
            skin: None,
            allow_outside_uris: false,
        }
    }
}

/// A triangle mesh skinned to a skeleton, in its bind pose.
///
/// Vertex `v` in a pose with joint world transforms `W` is
/// `Σ_i weights[v][i] · W[joints[v][i]] · inverse_bind[joints[v][i]] · positions[v]`
/// (see [`SkinnedMesh::skinned_positions`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SkinnedMesh {
    /// Mesh name (the glTF mesh's name, `mesh N` if it has none; `/P` is appended for primitive `P` of a
    /// mesh with several primitives).
    pub name: String,
    /// Vertex positions in the bind space (metres).
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals, one per vertex.
    pub normals: Vec<[f32; 3]>,
    /// Four skeleton joint indices per vertex.
    pub joints: Vec<[u16; 4]>,
    /// Four weights per vertex, summing to 1.
    pub weights: Vec<[f32; 4]>,
    /// Triangle list: three vertex indices per triangle.
    pub indices: Vec<u32>,
    /// Inverse bind matrix of every skeleton joint (joint-from-bind-space), in joint order.
    pub inverse_bind: Vec<DMat4>,
    /// World transform of the node that instantiated the mesh in the file it was read from (identity for
    /// generated meshes). glTF skinning ignores it: it is for information only.
    pub world_from_node: DMat4,
    /// Texture coordinate sets `TEXCOORD_0`, `TEXCOORD_1`, … (each one per vertex); empty for generated
    /// meshes.
    pub tex_coords: Vec<Vec<[f32; 2]>>,
    /// Index of the primitive's material in [`GltfImport::materials`] (`None`: the default material).
    pub material: Option<usize>,
}

/// Most texture coordinate sets read per primitive (`TEXCOORD_0` and `TEXCOORD_1`, as the core glTF
/// materials use).
pub const MAX_TEX_COORD_SETS: usize = 2;

/// An image of a glTF file, as bytes (never decoded).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GltfImage {
    /// The image's name, if it has one.
    pub name: Option<String>,
    /// Its MIME type (`image/png`, `image/jpeg`, …): as the file states it, else found from the bytes.
    pub mime_type: String,
    /// The encoded image.
    pub bytes: Vec<u8>,
}

/// The materials of a glTF file with the textures, samplers and images they use, kept as the file has
/// them (extensions included) so that a written GLB carries them unchanged. Indices inside the JSON
/// values refer to these lists, as in the file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GltfMaterials {
    /// The `materials` array.
    pub materials: Vec<Value>,
    /// The `textures` array (`sampler` and `source` index [`GltfMaterials::samplers`] and
    /// [`GltfMaterials::images`]).
    pub textures: Vec<Value>,
    /// The `samplers` array.
    pub samplers: Vec<Value>,
    /// The images, with their bytes (from buffer views, `data:` URIs or files beside the model).
    pub images: Vec<GltfImage>,
    /// Extensions used inside these materials, textures and samplers.
    pub extensions_used: Vec<String>,
    /// Those of them that the file lists as required.
    pub extensions_required: Vec<String>,
}

impl GltfMaterials {
    /// Whether there is nothing to write.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.materials.is_empty() && self.textures.is_empty() && self.images.is_empty()
    }
}

impl SkinnedMesh {
    /// Number of vertices.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Number of triangles.
    #[must_use]
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }

    /// Skinned vertex positions for joint world transforms `world_from_joint` (linear blend skinning).
    ///
    /// Influences naming a joint outside `world_from_joint` or `inverse_bind` are skipped.
    #[must_use]
    pub fn skinned_positions(&self, world_from_joint: &[DAffine3]) -> Vec<DVec3> {
        let skin: Vec<DMat4> = world_from_joint
            .iter()
            .zip(&self.inverse_bind)
            .map(|(w, ibm)| DMat4::from(*w) * *ibm)
            .collect();
        self.positions
            .iter()
            .zip(self.joints.iter().zip(&self.weights))
            .map(|(p, (js, ws))| {
                let p = DVec4::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]), 1.0);
                let mut out = DVec4::ZERO;
                for (j, w) in js.iter().zip(ws) {
                    if *w != 0.0
                        && let Some(m) = skin.get(usize::from(*j))
                    {
                        out += *m * p * f64::from(*w);
                    }
                }
                out.truncate()
            })
            .collect()
    }
}

/// A skinned character read from a glTF file.
#[derive(Clone, Debug)]
pub struct GltfImport {
    /// The character's name: the skin's name, else the file's stem.
    pub name: String,
    /// The skeleton (Y-up, metres; see the module documentation for what is baked in).
    pub skeleton: Skeleton,
    /// One frame holding the nodes' rest transforms (translations equal the skeleton's offsets).
    pub rest_pose: Clip,
    /// Every animation, in file order, as (name, clip).
    pub clips: Vec<(String, Clip)>,
    /// Every triangle primitive skinned to the skeleton.
    pub meshes: Vec<SkinnedMesh>,
    /// Every triangle primitive of a mesh that is not skinned but hangs under a joint node, bound
    /// rigidly to that joint (weight 1, an inverse bind that puts it where the file has it at rest).
    /// `RobotExpressive.glb` builds its body this way. The GLB writer writes them as skinned meshes
    /// (weight 1 on their joint).
    pub rigid_meshes: Vec<SkinnedMesh>,
    /// The file's materials, textures, samplers and images, which the meshes' `material` indices use.
    pub materials: GltfMaterials,
    /// glTF node index of every joint (`None` for a synthetic root).
    pub joint_nodes: Vec<Option<usize>>,
    /// Index of the skin that was read.
    pub skin_index: usize,
    /// Number of skins in the file.
    pub skin_count: usize,
    /// What was approximated or skipped, one sentence each.
    pub notes: Vec<String>,
}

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
fn entries<'v>(value: &'v Value, key: &str) -> impl Iterator<Item = (usize, &'v Value)> {
    value
        .get(key)
        .and_then(Value::as_array)
        .into_iter()
        .flatten()
        .enumerate()
}

/// Checks that every index in a glTF document refers to an element that exists; the error names the
/// JSON path (`animations[0].channels[2].target.node: 9999 is not below 58 (nodes)`).
fn check_references(root: &Value) -> Result<(), String> {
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
fn check_texture_refs(value: &Value, path: &str, textures: usize) -> Result<(), String> {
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
fn raw_json(bytes: &[u8]) -> Option<Value> {
    let text = if bytes.starts_with(GLB_MAGIC) {
        let len = u32::from_le_bytes(bytes.get(12..16)?.try_into().ok()?) as usize;
        bytes.get(20..20usize.checked_add(len)?)?
    } else {
        bytes
    };
    serde_json::from_slice(text).ok()
}

/// The MIME type of an encoded image, from its first bytes.
fn sniff_image(bytes: &[u8]) -> Option<&'static str> {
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
fn collect_extensions(value: &Value, out: &mut Vec<String>) {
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
fn read_materials(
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

fn format_error(file: &str, message: impl Into<String>) -> MotionError {
    MotionError::Format {
        file: file.to_owned(),
        message: message.into(),
    }
}

// ---------------------------------------------------------------------------------------------------
// Buffers and accessors
// ---------------------------------------------------------------------------------------------------

fn load_buffers<'a>(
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

fn load_uri(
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

fn short(s: &str) -> String {
    if s.chars().count() > 60 {
        format!("{}…", s.chars().take(60).collect::<String>())
    } else {
        s.to_owned()
    }
}

/// Decodes standard or URL-safe base64, with or without padding; whitespace is skipped.
fn decode_base64(text: &str) -> Option<Vec<u8>> {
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
fn percent_decode(text: &str) -> Option<Vec<u8>> {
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
struct Data<'a> {
    file: &'a str,
    doc: &'a gltf::Document,
    buffers: Vec<Cow<'a, [u8]>>,
}

/// Byte layout of one accessor element.
#[derive(Clone, Copy)]
struct ElementLayout {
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

fn read_component(bytes: &[u8], at: usize, data_type: DataType, normalized: bool) -> Option<f64> {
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
fn primitive_name(mesh: &gltf::Mesh<'_>, primitive: &gltf::Primitive<'_>) -> String {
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

/// A node's local transform as translation, rotation and scale.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Trs {
    t: DVec3,
    r: DQuat,
    s: DVec3,
}

impl Trs {
    fn affine(self) -> DAffine3 {
        DAffine3::from_scale_rotation_translation(self.s, self.r, self.t)
    }
}

struct NodeInfo {
    name: String,
    parent: Option<usize>,
    children: Vec<usize>,
    rest: Trs,
    /// No children, mesh, skin or camera: a candidate end-site marker.
    bare: bool,
}

/// The skeleton's joints and how they map to nodes.
struct Rig {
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
struct Pose {
    t: Vec<DVec3>,
    r: Vec<DQuat>,
    s: Vec<DVec3>,
    k: Vec<f64>,
}

fn read_nodes(data: &Data<'_>) -> Result<Vec<NodeInfo>, MotionError> {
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

fn build_rig(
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
struct Track {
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
struct AnimationTracks {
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

struct Importer<'d, 'a> {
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
fn inverse_binds(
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

fn unit_or_up(v: DVec3) -> [f32; 3] {
    let n = v.normalize_or_zero();
    let n = if n == DVec3::ZERO { DVec3::Y } else { n };
    [n.x as f32, n.y as f32, n.z as f32]
}

/// Area-weighted vertex normals of a triangle list.
fn compute_normals(positions: &[[f32; 3]], indices: &[u32]) -> Vec<[f32; 3]> {
    let p = |i: u32| {
        positions.get(i as usize).map_or(DVec3::ZERO, |v| {
            DVec3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))
        })
    };
    let mut sums = vec![DVec3::ZERO; positions.len()];
    for tri in indices.chunks_exact(3) {
        let (a, b, c) = (tri[0], tri[1], tri[2]);
        let n = (p(b) - p(a)).cross(p(c) - p(a));
        for i in [a, b, c] {
            if let Some(s) = sums.get_mut(i as usize) {
                *s += n;
            }
        }
    }
    sums.into_iter().map(unit_or_up).collect()
}

// ---------------------------------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------------------------------

/// One character for [`write_scene_glb`]: a skeleton with its clips and meshes.
#[derive(Clone, Copy, Debug)]
pub struct GlbCharacter<'a> {
    /// Name of the character's root node and skins.
    pub name: &'a str,
    /// The skeleton; its offsets become the joint nodes' translations.
    pub skeleton: &'a Skeleton,
    /// Frame 0 gives the joint nodes' rest rotations and scales (its translations are not used);
    /// `None`: identity rotations and unit scales, the skeleton's own rest pose.
    pub rest_pose: Option<&'a Clip>,
    /// Clips as (name, clip); clips of the same name in several characters become one glTF animation.
    pub clips: &'a [(String, Clip)],
    /// Meshes skinned to the skeleton (each with its inverse bind matrices; a `material` index refers to
    /// [`GlbCharacter::materials`] and is dropped without them).
    pub meshes: &'a [SkinnedMesh],
    /// More meshes, bound rigidly to one joint each ([`GltfImport::rigid_meshes`]); written like
    /// [`GlbCharacter::meshes`].
    pub rigid_meshes: &'a [SkinnedMesh],
    /// The materials, textures and images the meshes' `material` indices refer to.
    pub materials: Option<&'a GltfMaterials>,
}

impl<'a> GlbCharacter<'a> {
    /// A character with a skeleton only (no clip, no mesh, its rest pose).
    #[must_use]
    pub fn new(name: &'a str, skeleton: &'a Skeleton) -> Self {
        Self {
            name,
            skeleton,
            rest_pose: None,
            clips: &[],
            meshes: &[],
            rigid_meshes: &[],
            materials: None,
        }
    }

    /// Everything a [`GltfImport`] holds: skeleton, rest pose, clips, skinned and rigid meshes, and
    /// their materials, textures and images.
    #[must_use]
    pub fn from_import(import: &'a GltfImport) -> Self {
        Self {
            name: &import.name,
            skeleton: &import.skeleton,
            rest_pose: Some(&import.rest_pose),
            clips: &import.clips,
            meshes: &import.meshes,
            rigid_meshes: &import.rigid_meshes,
            materials: Some(&import.materials),
        }
    }

    /// The skinned and the rigid meshes, in that order.
    fn all_meshes(&self) -> impl Iterator<Item = &'a SkinnedMesh> + use<'a> {
        self.meshes.iter().chain(self.rigid_meshes.iter())
    }
}

/// Writes one character (called `character`) as GLB bytes; see [`write_scene_glb`].
pub fn write_glb(
    skeleton: &Skeleton,
    clips: &[(String, Clip)],
    mesh: Option<&SkinnedMesh>,
) -> Result<Vec<u8>, MotionError> {
    write_scene_glb(&[GlbCharacter {
        name: "character",
        skeleton,
        rest_pose: None,
        clips,
        meshes: mesh.map_or(&[], std::slice::from_ref),
        rigid_meshes: &[],
        materials: None,
    }])
}

/// Writes one character to a GLB file atomically; see [`write_glb`].
pub fn write_glb_file(
    path: &Path,
    skeleton: &Skeleton,
    clips: &[(String, Clip)],
    mesh: Option<&SkinnedMesh>,
) -> Result<(), MotionError> {
    crate::io::write_atomic(path, &write_glb(skeleton, clips, mesh)?)
}

/// Writes several characters into one GLB file atomically; see [`write_scene_glb`].
pub fn write_scene_glb_file(
    path: &Path,
    characters: &[GlbCharacter<'_>],
) -> Result<(), MotionError> {
    crate::io::write_atomic(path, &write_scene_glb(characters)?)
}

const FLOAT: u32 = 5126;
const UNSIGNED_SHORT: u32 = 5123;
const UNSIGNED_INT: u32 = 5125;
const ARRAY_BUFFER: u32 = 34_962;
const ELEMENT_ARRAY_BUFFER: u32 = 34_963;
const GLB_MAGIC: &[u8; 4] = b"glTF";
const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;

/// The binary chunk being built, with its buffer views and accessors.
#[derive(Default)]
struct Bin {
    bytes: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

fn components(ty: &str) -> usize {
    match ty {
        "VEC2" => 2,
        "VEC3" => 3,
        "VEC4" => 4,
        "MAT4" => 16,
        _ => 1,
    }
}

impl Bin {
    fn view(&mut self, data: &[u8], target: Option<u32>) -> usize {
        while !self.bytes.len().is_multiple_of(4) {
            self.bytes.push(0);
        }
        let offset = self.bytes.len();
        self.bytes.extend_from_slice(data);
        let mut view = json!({ "buffer": 0, "byteOffset": offset, "byteLength": data.len() });
        if let Some(target) = target {
            view["target"] = json!(target);
        }
        self.views.push(view);
        self.views.len() - 1
    }

    fn accessor(&mut self, view: usize, component_type: u32, count: usize, ty: &str) -> usize {
        self.accessors.push(json!({
            "bufferView": view,
            "componentType": component_type,
            "count": count,
            "type": ty,
        }));
        self.accessors.len() - 1
    }

    fn floats(&mut self, values: &[f32], ty: &str, target: Option<u32>, min_max: bool) -> usize {
        let c = components(ty);
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, target);
        let index = self.accessor(view, FLOAT, values.len() / c, ty);
        if min_max {
            let mut lo = vec![f32::INFINITY; c];
            let mut hi = vec![f32::NEG_INFINITY; c];
            for element in values.chunks_exact(c) {
                for ((l, h), v) in lo.iter_mut().zip(hi.iter_mut()).zip(element) {
                    *l = l.min(*v);
                    *h = h.max(*v);
                }
            }
            if let Some(acc) = self.accessors.last_mut() {
                acc["min"] = json!(lo.iter().map(|v| f64::from(*v)).collect::<Vec<_>>());
                acc["max"] = json!(hi.iter().map(|v| f64::from(*v)).collect::<Vec<_>>());
            }
        }
        index
    }

    fn u16s(&mut self, values: &[u16], ty: &str, target: Option<u32>) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, target);
        self.accessor(view, UNSIGNED_SHORT, values.len() / components(ty), ty)
    }

    fn u32s(&mut self, values: &[u32], ty: &str, target: Option<u32>) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, target);
        self.accessor(view, UNSIGNED_INT, values.len() / components(ty), ty)
    }
}

/// Converts to `f32`, failing on values that do not fit.
fn to_f32(values: impl IntoIterator<Item = f64>, what: &str) -> Result<Vec<f32>, MotionError> {
    let out: Vec<f32> = values.into_iter().map(|v| v as f32).collect();
    if out.iter().all(|v| v.is_finite()) {
        Ok(out)
    } else {
        Err(MotionError::invalid(format!(
            "{what}: a value is not finite or too large for 32-bit floats"
        )))
    }
}

/// Local rest transforms written on the joint nodes of a character.
fn rest_trs(ch: &GlbCharacter<'_>) -> Vec<Trs> {
    let n = ch.skeleton.joint_count();
    (0..n)
        .map(|j| Trs {
            t: ch.skeleton.offsets().get(j).copied().unwrap_or(DVec3::ZERO),
            r: ch
                .rest_pose
                .and_then(|c| c.rotations(0).get(j).copied())
                .unwrap_or(DQuat::IDENTITY),
            s: ch
                .rest_pose
                .and_then(|c| c.scales(0))
                .and_then(|s| s.get(j).copied())
                .unwrap_or(DVec3::ONE),
        })
        .collect()
}

fn world_of(skeleton: &Skeleton, local: &[Trs]) -> Vec<DAffine3> {
    let mut world: Vec<DAffine3> = Vec::with_capacity(local.len());
    for (j, trs) in local.iter().enumerate() {
        let m = trs.affine();
        let parent = skeleton
            .parents()
            .get(j)
            .copied()
            .flatten()
            .and_then(|p| world.get(p).copied());
        world.push(parent.map_or(m, |p| p * m));
    }
    world
}

fn check_character(ch: &GlbCharacter<'_>) -> Result<(), MotionError> {
    let who = |m: String| MotionError::invalid(format!("character \"{}\": {m}", ch.name));
    let n = ch.skeleton.joint_count();
    if let Some(rest) = ch.rest_pose {
        rest.check_skeleton(ch.skeleton)
            .map_err(|e| who(format!("rest pose: {e}")))?;
        if rest.frame_count() == 0 {
            return Err(who("the rest pose has no frame".into()));
        }
    }
    for (i, (name, clip)) in ch.clips.iter().enumerate() {
        clip.check_skeleton(ch.skeleton)
            .map_err(|e| who(format!("clip \"{name}\": {e}")))?;
        if clip.frame_count() == 0 {
            return Err(who(format!("clip \"{name}\" has no frame")));
        }
        if ch.clips.iter().take(i).any(|(other, _)| other == name) {
            return Err(who(format!("two clips are called \"{name}\"")));
        }
    }
    if n > usize::from(u16::MAX) + 1 && ch.all_meshes().next().is_some() {
        return Err(who(format!(
            "{n} joints cannot skin a mesh: glTF joint indices are 16-bit here (at most 65 536 joints)"
        )));
    }
    for mesh in ch.all_meshes() {
        let m = &mesh.name;
        let v = mesh.vertex_count();
        if let Some(set) = mesh
            .tex_coords
            .iter()
            .position(|uv| uv.len() != v || !uv.iter().flatten().all(|x| x.is_finite()))
        {
            return Err(who(format!(
                "mesh \"{m}\": TEXCOORD_{set} needs {v} finite values"
            )));
        }
        // A material index without a library is dropped (the mesh written with the default material).
        if let (Some(k), Some(library)) = (mesh.material, ch.materials.filter(|l| !l.is_empty())) {
            let count = library.materials.len();
            if k >= count {
                return Err(who(format!(
                    "mesh \"{m}\" uses material {k}, but there are {count}"
                )));
            }
        }
        if v == 0 || mesh.indices.is_empty() || !mesh.indices.len().is_multiple_of(3) {
            return Err(who(format!(
                "mesh \"{m}\" needs vertices and a whole number of triangles ({v} vertices, {} indices)",
                mesh.indices.len()
            )));
        }
        if mesh.joints.len() != v
            || mesh.weights.len() != v
            || !(mesh.normals.is_empty() || mesh.normals.len() == v)
        {
            return Err(who(format!(
                "mesh \"{m}\": {v} positions but {} normals, {} joints, {} weights",
                mesh.normals.len(),
                mesh.joints.len(),
                mesh.weights.len()
            )));
        }
        if let Some(i) = mesh.indices.iter().position(|&i| i as usize >= v) {
            return Err(who(format!("mesh \"{m}\": index {i} is not below {v}")));
        }
        if mesh.joints.iter().flatten().any(|&j| usize::from(j) >= n) {
            return Err(who(format!(
                "mesh \"{m}\" uses a joint index not below {n}"
            )));
        }
        if mesh.inverse_bind.len() != n || !mesh.inverse_bind.iter().all(DMat4::is_finite) {
            return Err(who(format!(
                "mesh \"{m}\": {} inverse bind matrices (all finite) needed for {n} joints, found {}",
                n,
                mesh.inverse_bind.len()
            )));
        }
        if !mesh.positions.iter().flatten().all(|x| x.is_finite()) {
            return Err(who(format!("mesh \"{m}\": a position is not finite")));
        }
    }
    Ok(())
}

/// The materials, textures, samplers and images of every character being written, renumbered into one
/// list each.
#[derive(Default)]
struct LibraryOut {
    materials: Vec<Value>,
    textures: Vec<Value>,
    samplers: Vec<Value>,
    images: Vec<Value>,
    extensions_used: Vec<String>,
    extensions_required: Vec<String>,
}

/// Adds `by` to every texture index of a material: the `index` of each texture reference (an object
/// under a key ending in `Texture`, such as `baseColorTexture` or an extension's `clearcoatTexture`).
fn shift_texture_refs(value: &mut Value, by: usize) {
    match value {
        Value::Object(map) => {
            for (key, v) in map.iter_mut() {
                if key.ends_with("Texture")
                    && let Some(i) = v.get("index").and_then(Value::as_u64)
                {
                    v["index"] = json!(i as usize + by);
                }
                shift_texture_refs(v, by);
            }
        }
        Value::Array(items) => {
            for v in items {
                shift_texture_refs(v, by);
            }
        }
        _ => {}
    }
}

/// Adds `by` to `key` of `value` when it is an index.
fn shift_index(value: &mut Value, key: &str, by: usize) {
    if let Some(i) = value.get(key).and_then(Value::as_u64) {
        value[key] = json!(i as usize + by);
    }
}

impl LibraryOut {
    /// Appends a character's library (images into `bin`); returns the index its material 0 gets.
    fn add(&mut self, bin: &mut Bin, library: Option<&GltfMaterials>) -> Option<usize> {
        let library = library.filter(|l| !l.is_empty())?;
        let (material_base, texture_base) = (self.materials.len(), self.textures.len());
        let (sampler_base, image_base) = (self.samplers.len(), self.images.len());
        for image in &library.images {
            let view = bin.view(&image.bytes, None);
            let mut value = json!({ "bufferView": view, "mimeType": image.mime_type });
            if let Some(name) = &image.name {
                value["name"] = json!(name);
            }
            self.images.push(value);
        }
        self.samplers.extend(library.samplers.iter().cloned());
        for texture in &library.textures {
            let mut t = texture.clone();
            shift_index(&mut t, "sampler", sampler_base);
            shift_index(&mut t, "source", image_base);
            // Extensions that name an image of their own (KHR_texture_basisu, EXT_texture_webp, …).
            if let Some(Value::Object(ext)) = t.get_mut("extensions") {
                for e in ext.values_mut() {
                    shift_index(e, "source", image_base);
                }
            }
            self.textures.push(t);
        }
        for material in &library.materials {
            let mut m = material.clone();
            shift_texture_refs(&mut m, texture_base);
            self.materials.push(m);
        }
        for e in &library.extensions_used {
            if !self.extensions_used.contains(e) {
                self.extensions_used.push(e.clone());
            }
        }
        for e in &library.extensions_required {
            if !self.extensions_required.contains(e) {
                self.extensions_required.push(e.clone());
            }
        }
        Some(material_base)
    }

    /// Puts the lists into the glTF root (empty ones left out, as the specification asks).
    fn finish(self, root: &mut Value) {
        for (key, list) in [
            ("materials", self.materials),
            ("textures", self.textures),
            ("samplers", self.samplers),
            ("images", self.images),
        ] {
            if !list.is_empty() {
                root[key] = json!(list);
            }
        }
        if !self.extensions_used.is_empty() {
            root["extensionsUsed"] = json!(self.extensions_used);
        }
        if !self.extensions_required.is_empty() {
            root["extensionsRequired"] = json!(self.extensions_required);
        }
    }
}

/// Writes characters into one GLB: one root node, skin(s) and meshes per character, animations merged
/// by clip name (see the module documentation for the layout).
pub fn write_scene_glb(characters: &[GlbCharacter<'_>]) -> Result<Vec<u8>, MotionError> {
    write_scene_glb_with_props(characters, &[])
}

fn check_prop(prop: &GlbProp<'_>) -> Result<(), MotionError> {
    let who = |m: &str| MotionError::invalid(format!("prop \"{}\": {m}", prop.name));
    if prop.parts.is_empty() || prop.poses.is_empty() {
        return Err(who("needs at least one box and one pose"));
    }
    if !(prop.frame_time.is_finite() && prop.frame_time > 0.0) {
        return Err(who("the frame time is not a positive number"));
    }
    let finite = |v: DVec3| v.is_finite() && v.abs().max_element() < 1e30;
    if !prop.parts.iter().all(|(c, s)| finite(*c) && finite(*s))
        || !prop
            .poses
            .iter()
            .all(|p| finite(p.translation) && p.matrix3.is_finite())
    {
        return Err(who("a box or a pose is not finite"));
    }
    Ok(())
}

/// [`write_scene_glb`] with props: each prop a node carrying a mesh of its boxes and a material of its
/// colour, its poses written as translation and rotation channels in the animation it names.
pub fn write_scene_glb_with_props(
    characters: &[GlbCharacter<'_>],
    props: &[GlbProp<'_>],
) -> Result<Vec<u8>, MotionError> {
    if characters.is_empty() {
        return Err(MotionError::invalid("no character to write"));
    }
    for ch in characters {
        check_character(ch)?;
    }
    for prop in props {
        check_prop(prop)?;
    }
    let mut bin = Bin::default();
    let mut nodes: Vec<Value> = Vec::new();
    let mut scene_roots: Vec<usize> = Vec::new();
    let mut skins: Vec<Value> = Vec::new();
    let mut meshes: Vec<Value> = Vec::new();
    let mut mesh_nodes: Vec<Value> = Vec::new();
    let mut joint_bases: Vec<usize> = Vec::new();
    let mut library = LibraryOut::default();
    for ch in characters {
        let n = ch.skeleton.joint_count();
        let names = ch.skeleton.names();
        let rest = rest_trs(ch);
        let char_node = nodes.len();
        let base = char_node + 1;
        joint_bases.push(base);
        scene_roots.push(char_node);
        nodes.push(json!({ "name": ch.name, "children": [base] }));
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (j, p) in ch.skeleton.parents().iter().enumerate() {
            if let Some(list) = p.and_then(|p| children.get_mut(p)) {
                list.push(base + j);
            }
        }
        let mut end_nodes: Vec<Value> = Vec::new();
        for (j, trs) in rest.iter().enumerate() {
            let name = names.get(j).map_or("", String::as_str);
            let mut kids = children.get(j).cloned().unwrap_or_default();
            if let Some(Some(e)) = ch.skeleton.end_sites().get(j) {
                kids.push(base + n + end_nodes.len());
                end_nodes
                    .push(json!({ "name": format!("{name}_end"), "translation": [e.x, e.y, e.z] }));
            }
            let mut node = json!({
                "name": name,
                "translation": [trs.t.x, trs.t.y, trs.t.z],
                "rotation": [trs.r.x, trs.r.y, trs.r.z, trs.r.w],
            });
            if trs.s != DVec3::ONE {
                node["scale"] = json!([trs.s.x, trs.s.y, trs.s.z]);
            }
            if !kids.is_empty() {
                node["children"] = json!(kids);
            }
            nodes.push(node);
        }
        nodes.extend(end_nodes);

        // Skins: one per distinct set of inverse bind matrices.
        let mut ibm_sets: Vec<Vec<DMat4>> = Vec::new();
        if ch.all_meshes().next().is_none() {
            ibm_sets.push(
                world_of(ch.skeleton, &rest)
                    .iter()
                    .map(|w| DMat4::from(*w).inverse())
                    .collect(),
            );
        }
        // Each mesh takes the first set it can be expressed in (re-expressed meshes are rebound
        // copies), else a new set of its own.
        let mut mesh_skin = Vec::new();
        let mut rebound: Vec<Cow<'_, SkinnedMesh>> = Vec::new();
        for mesh in ch.all_meshes() {
            let found = ibm_sets.iter().enumerate().find_map(|(k, set)| {
                if *set == mesh.inverse_bind {
                    Some((k, Cow::Borrowed(mesh)))
                } else {
                    rebind(mesh, set).map(|m| (k, Cow::Owned(m)))
                }
            });
            let (set, mesh) = found.unwrap_or_else(|| {
                ibm_sets.push(mesh.inverse_bind.clone());
                (ibm_sets.len() - 1, Cow::Borrowed(mesh))
            });
            mesh_skin.push(skins.len() + set);
            rebound.push(mesh);
        }
        for set in &ibm_sets {
            let values = to_f32(
                set.iter().flat_map(DMat4::to_cols_array),
                &format!("character \"{}\": inverse bind matrices", ch.name),
            )?;
            let acc = bin.floats(&values, "MAT4", None, false);
            skins.push(json!({
                "name": ch.name,
                "joints": (base..base + n).collect::<Vec<_>>(),
                "inverseBindMatrices": acc,
                "skeleton": base,
            }));
        }

        let material_base = library.add(&mut bin, ch.materials);
        for (mesh, skin) in rebound.iter().map(AsRef::as_ref).zip(mesh_skin) {
            let what = format!("character \"{}\" mesh \"{}\"", ch.name, mesh.name);
            let positions: Vec<f32> = mesh.positions.iter().flatten().copied().collect();
            let normals: Vec<[f32; 3]> = if mesh.normals.is_empty() {
                compute_normals(&mesh.positions, &mesh.indices)
            } else {
                mesh.normals
                    .iter()
                    .map(|n| {
                        unit_or_up(DVec3::new(
                            f64::from(n[0]),
                            f64::from(n[1]),
                            f64::from(n[2]),
                        ))
                    })
                    .collect()
            };
            let normals: Vec<f32> = normals.iter().flatten().copied().collect();
            let (joints, weights) = skin_attributes(mesh);
            let weights = to_f32(weights, &what)?;
            let position = bin.floats(&positions, "VEC3", Some(ARRAY_BUFFER), true);
            let normal = bin.floats(&normals, "VEC3", Some(ARRAY_BUFFER), false);
            let joint = bin.u16s(&joints, "VEC4", Some(ARRAY_BUFFER));
            let weight = bin.floats(&weights, "VEC4", Some(ARRAY_BUFFER), false);
            let mut attributes = json!({
                "POSITION": position,
                "NORMAL": normal,
                "JOINTS_0": joint,
                "WEIGHTS_0": weight,
            });
            for (set, uv) in mesh.tex_coords.iter().enumerate() {
                let values: Vec<f32> = uv.iter().flatten().copied().collect();
                attributes[format!("TEXCOORD_{set}")] =
                    json!(bin.floats(&values, "VEC2", Some(ARRAY_BUFFER), false));
            }
            let indices = bin.u32s(&mesh.indices, "SCALAR", Some(ELEMENT_ARRAY_BUFFER));
            mesh_nodes.push(json!({
                "name": format!("{} {}", ch.name, mesh.name),
                "mesh": meshes.len(),
                "skin": skin,
            }));
            let mut primitive = json!({
                "attributes": attributes,
                "indices": indices,
                "mode": 4,
            });
            if let (Some(k), Some(base)) = (mesh.material, material_base) {
                primitive["material"] = json!(base + k);
            }
            meshes.push(json!({ "name": mesh.name, "primitives": [primitive] }));
        }
    }
    for node in mesh_nodes {
        scene_roots.push(nodes.len());
        nodes.push(node);
    }
    let mut prop_nodes = Vec::with_capacity(props.len());
    for prop in props {
        let (positions, normals, indices) = boxes_geometry(prop.parts);
        let position = bin.floats(&positions, "VEC3", Some(ARRAY_BUFFER), true);
        let normal = bin.floats(&normals, "VEC3", Some(ARRAY_BUFFER), false);
        let indices = bin.u32s(&indices, "SCALAR", Some(ELEMENT_ARRAY_BUFFER));
        let material = library.materials.len();
        let [r, g, b] = prop.color;
        library.materials.push(json!({
            "name": prop.name,
            "pbrMetallicRoughness": {
                "baseColorFactor": [r, g, b, 1.0],
                "metallicFactor": 0.0,
                "roughnessFactor": 0.8,
            },
        }));
        let first = prop.poses[0];
        let (_, q, t) = DMat4::from(first).to_scale_rotation_translation();
        prop_nodes.push(nodes.len());
        scene_roots.push(nodes.len());
        nodes.push(json!({
            "name": prop.name,
            "mesh": meshes.len(),
            "translation": [t.x, t.y, t.z],
            "rotation": [q.x, q.y, q.z, q.w],
        }));
        meshes.push(json!({
            "name": prop.name,
            "primitives": [{
                "attributes": { "POSITION": position, "NORMAL": normal },
                "indices": indices,
                "material": material,
                "mode": 4,
            }],
        }));
    }

    // Animations, merged by clip name in order of first appearance.
    let mut clip_names: Vec<&str> = Vec::new();
    for ch in characters {
        for (name, _) in ch.clips {
            if !clip_names.contains(&name.as_str()) {
                clip_names.push(name);
            }
        }
    }
    for prop in props {
        if !clip_names.contains(&prop.animation) {
            clip_names.push(prop.animation);
        }
    }
    let mut animations: Vec<Value> = Vec::new();
    for name in clip_names {
        let mut samplers: Vec<Value> = Vec::new();
        let mut channels: Vec<Value> = Vec::new();
        for (ch, base) in characters.iter().zip(&joint_bases) {
            let Some((_, clip)) = ch.clips.iter().find(|(n, _)| n == name) else {
                continue;
            };
            let what = format!("character \"{}\" clip \"{name}\"", ch.name);
            write_clip(
                &mut bin,
                ch,
                clip,
                *base,
                &what,
                &mut samplers,
                &mut channels,
            )?;
        }
        for (prop, &node) in props.iter().zip(&prop_nodes) {
            if prop.animation == name {
                write_prop_track(&mut bin, prop, node, &mut samplers, &mut channels)?;
            }
        }
        animations.push(json!({ "name": name, "samplers": samplers, "channels": channels }));
    }

    let mut root = json!({
        "asset": { "version": "2.0", "generator": "Troupe motion-core" },
        "scene": 0,
        "scenes": [{ "nodes": scene_roots }],
        "nodes": nodes,
        "skins": skins,
    });
    if !meshes.is_empty() {
        root["meshes"] = json!(meshes);
    }
    library.finish(&mut root);
    if !animations.is_empty() {
        root["animations"] = json!(animations);
    }
    while !bin.bytes.len().is_multiple_of(4) {
        bin.bytes.push(0);
    }
    root["accessors"] = json!(bin.accessors);
    root["bufferViews"] = json!(bin.views);
    root["buffers"] = json!([{ "byteLength": bin.bytes.len() }]);
    assemble_glb(&root, &bin.bytes)
}

/// `mesh` re-expressed against the inverse binds `set`, when every vertex allows it: a vertex skins to
/// `Σ wᵢ Wᵢ Bᵢ p`, which equals `Σ wᵢ Wᵢ Cᵢ (Cᵢ⁻¹ Bᵢ) p`, so with one matrix `M = Cᵢ⁻¹ Bᵢ` shared by all
/// its joints it is `M p` under the binds `C`. Rigidly bound meshes (one joint per vertex, such as
/// `RobotExpressive`'s body parts) always can, so they share their character's skin.
fn rebind(mesh: &SkinnedMesh, set: &[DMat4]) -> Option<SkinnedMesh> {
    if set.len() != mesh.inverse_bind.len() {
        return None;
    }
    let change = |j: u16| -> Option<DMat4> {
        let (c, b) = (
            set.get(usize::from(j))?,
            mesh.inverse_bind.get(usize::from(j))?,
        );
        let m = c.inverse() * *b;
        m.is_finite().then_some(m)
    };
    let mut out = mesh.clone();
    for (v, (js, ws)) in mesh.joints.iter().zip(&mesh.weights).enumerate() {
        let mut m: Option<DMat4> = None;
        for (j, w) in js.iter().zip(ws) {
            if *w == 0.0 {
                continue;
            }
            let here = change(*j)?;
            match m {
                None => m = Some(here),
                Some(first) if first.abs_diff_eq(here, 1e-9) => {}
                Some(_) => return None,
            }
        }
        let m = m.unwrap_or(DMat4::IDENTITY);
        let p = mesh.positions.get(v)?;
        let q = m.transform_point3(DVec3::new(
            f64::from(p[0]),
            f64::from(p[1]),
            f64::from(p[2]),
        ));
        out.positions[v] = [q.x as f32, q.y as f32, q.z as f32];
        if let Some(n) = mesh.normals.get(v) {
            let normal_matrix = glam::DMat3::from_mat4(m).inverse().transpose();
            let n = normal_matrix * DVec3::new(f64::from(n[0]), f64::from(n[1]), f64::from(n[2]));
            out.normals[v] = unit_or_up(n);
        }
    }
    out.inverse_bind = set.to_vec();
    Some(out)
}

/// `JOINTS_0` and normalised `WEIGHTS_0` of a mesh, flattened.
fn skin_attributes(mesh: &SkinnedMesh) -> (Vec<u16>, Vec<f64>) {
    let mut joints = Vec::with_capacity(mesh.joints.len() * 4);
    let mut weights = Vec::with_capacity(mesh.weights.len() * 4);
    for (js, ws) in mesh.joints.iter().zip(&mesh.weights) {
        let mut w = ws.map(|w| {
            if w.is_finite() && w > 0.0 {
                f64::from(w)
            } else {
                0.0
            }
        });
        let sum: f64 = w.iter().sum();
        let mut j = *js;
        if sum > 0.0 {
            for x in &mut w {
                *x /= sum;
            }
        } else {
            w = [1.0, 0.0, 0.0, 0.0];
        }
        // Unused influences point at joint 0 (the validator rejects a joint listed twice for a vertex
        // only when both have weight; zeroing keeps files tidy).
        for (jj, ww) in j.iter_mut().zip(&w) {
            if *ww == 0.0 {
                *jj = 0;
            }
        }
        joints.extend_from_slice(&j);
        weights.extend_from_slice(&w);
    }
    (joints, weights)
}

/// Samplers and channels of one character's clip.
fn write_clip(
    bin: &mut Bin,
    ch: &GlbCharacter<'_>,
    clip: &Clip,
    base: usize,
    what: &str,
    samplers: &mut Vec<Value>,
    channels: &mut Vec<Value>,
) -> Result<(), MotionError> {
    let frames = clip.frame_count();
    let n = ch.skeleton.joint_count();
    let rest = rest_trs(ch);
    let times = to_f32((0..frames).map(|f| f as f64 * clip.frame_time()), what)?;
    if times.windows(2).any(|w| w[1] <= w[0]) {
        return Err(MotionError::invalid(format!(
            "{what}: {frames} frames are too many for 32-bit key times"
        )));
    }
    let input = bin.floats(&times, "SCALAR", None, true);
    let mut add = |bin: &mut Bin, values: Vec<f32>, ty: &str, node: usize, path: &str| {
        let output = bin.floats(&values, ty, None, false);
        channels
            .push(json!({ "sampler": samplers.len(), "target": { "node": node, "path": path } }));
        samplers.push(json!({ "input": input, "output": output, "interpolation": "LINEAR" }));
    };
    for (j, trs) in rest.iter().enumerate().take(n) {
        let node = base + j;
        let track: Vec<DVec3> = (0..frames).map(|f| clip.translations(f)[j]).collect();
        if track
            .iter()
            .any(|t| (*t - trs.t).abs().max_element() > 1e-9)
        {
            let values = to_f32(track.iter().flat_map(DVec3::to_array), what)?;
            add(bin, values, "VEC3", node, "translation");
        }
        let mut previous = trs.r;
        let mut values = Vec::with_capacity(frames * 4);
        for f in 0..frames {
            let mut q = clip.rotations(f)[j].normalize();
            if q.dot(previous) < 0.0 {
                q = -q;
            }
            previous = q;
            values.extend(q.to_array());
        }
        add(bin, to_f32(values, what)?, "VEC4", node, "rotation");
        if clip.scales(0).is_some() {
            let track: Vec<DVec3> = (0..frames)
                .map(|f| clip.scales(f).map_or(DVec3::ONE, |s| s[j]))
                .collect();
            if track
                .iter()
                .any(|s| (*s - trs.s).abs().max_element() > 1e-9)
            {
                let values = to_f32(track.iter().flat_map(DVec3::to_array), what)?;
                add(bin, values, "VEC3", node, "scale");
            }
        }
    }
    Ok(())
}

/// Translation and rotation channels of a prop's node.
fn write_prop_track(
    bin: &mut Bin,
    prop: &GlbProp<'_>,
    node: usize,
    samplers: &mut Vec<Value>,
    channels: &mut Vec<Value>,
) -> Result<(), MotionError> {
    let what = format!("prop \"{}\"", prop.name);
    let frames = prop.poses.len();
    let times = to_f32((0..frames).map(|f| f as f64 * prop.frame_time), &what)?;
    if times.windows(2).any(|w| w[1] <= w[0]) {
        return Err(MotionError::invalid(format!(
            "{what}: {frames} frames are too many for 32-bit key times"
        )));
    }
    let input = bin.floats(&times, "SCALAR", None, true);
    let mut translations = Vec::with_capacity(frames * 3);
    let mut rotations = Vec::with_capacity(frames * 4);
    let mut previous = DQuat::IDENTITY;
    for pose in prop.poses {
        let (_, q, t) = DMat4::from(*pose).to_scale_rotation_translation();
        let q = if q.dot(previous) < 0.0 { -q } else { q };
        previous = q;
        translations.extend(t.to_array());
        rotations.extend(q.to_array());
    }
    for (values, ty, path) in [
        (translations, "VEC3", "translation"),
        (rotations, "VEC4", "rotation"),
    ] {
        let output = bin.floats(&to_f32(values, &what)?, ty, None, false);
        channels
            .push(json!({ "sampler": samplers.len(), "target": { "node": node, "path": path } }));
        samplers.push(json!({ "input": input, "output": output, "interpolation": "LINEAR" }));
    }
    Ok(())
}

/// Packs JSON and binary chunks into GLB bytes (both padded to 4 bytes: JSON with spaces, BIN with zeros).
fn assemble_glb(json: &Value, bin: &[u8]) -> Result<Vec<u8>, MotionError> {
    let mut text = serde_json::to_vec(json)
        .map_err(|e| MotionError::invalid(format!("cannot serialise glTF JSON: {e}")))?;
    while !text.len().is_multiple_of(4) {
        text.push(b' ');
    }
    let mut bin = bin.to_vec();
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + text.len() + if bin.is_empty() { 0 } else { 8 + bin.len() };
    let as_u32 =
        |n: usize| u32::try_from(n).map_err(|_| MotionError::invalid("the GLB would exceed 4 GiB"));
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(GLB_MAGIC);
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&as_u32(total)?.to_le_bytes());
    out.extend_from_slice(&as_u32(text.len())?.to_le_bytes());
    out.extend_from_slice(&CHUNK_JSON.to_le_bytes());
    out.extend_from_slice(&text);
    if !bin.is_empty() {
        out.extend_from_slice(&as_u32(bin.len())?.to_le_bytes());
        out.extend_from_slice(&CHUNK_BIN.to_le_bytes());
        out.extend_from_slice(&bin);
    }
    Ok(out)
}

/// The meshes of `import`, skinned and rigid, fitted to `skeleton`: the same joints as the import's
/// (by name), possibly rescaled by a scene (units detected from the figure's height). Meshes whose
/// inverse binds do not agree with the imported skeleton are left out (see below); an empty list when
/// the joints differ.
///
/// With joints `W' = S W S⁻¹` (`S` a uniform scale, the ratio of the skeletons' total bone lengths),
/// vertices `S v` and inverse binds `S B S⁻¹` skin to `S (W B v)`. A mesh is kept when at the rest pose
/// every vertex lies within the joints' bounding box grown by half its diagonal and 30 cm: a file whose
/// inverse binds do not agree with its skeleton puts its vertices metres away, scattered pieces.
#[must_use]
pub fn meshes_for(import: &GltfImport, skeleton: &Skeleton) -> Vec<SkinnedMesh> {
    let joints = skeleton.joint_count();
    if import.skeleton.names() != skeleton.names() {
        return Vec::new();
    }
    let mut rest = Vec::new();
    import
        .rest_pose
        .world_transforms(&import.skeleton, 0, &mut rest);
    let length = |sk: &Skeleton| sk.offsets().iter().map(|o| o.length()).sum::<f64>();
    let file_length = length(&import.skeleton);
    let scale = if file_length > 1e-9 {
        length(skeleton) / file_length
    } else {
        1.0
    };
    let s = DMat4::from_scale(DVec3::splat(scale));
    let s_inv = DMat4::from_scale(DVec3::splat(1.0 / scale));
    import
        .meshes
        .iter()
        .chain(&import.rigid_meshes)
        .filter(|m| m.inverse_bind.len() == joints && bound_at_rest(m, &rest))
        .map(|m| {
            let mut m = m.clone();
            if (scale - 1.0).abs() > 1e-9 {
                for p in &mut m.positions {
                    *p = p.map(|x| (f64::from(x) * scale) as f32);
                }
                for b in &mut m.inverse_bind {
                    *b = s * *b * s_inv;
                }
            }
            m
        })
        .collect()
}

/// Whether `mesh` skins onto the skeleton at the rest pose `rest` (see [`meshes_for`]).
fn bound_at_rest(mesh: &SkinnedMesh, rest: &[DAffine3]) -> bool {
    if rest.is_empty() || mesh.positions.is_empty() {
        return false;
    }
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for w in rest {
        lo = lo.min(w.translation);
        hi = hi.max(w.translation);
    }
    let margin = 0.5 * (hi - lo).length() + 0.3;
    let (lo, hi) = (lo - DVec3::splat(margin), hi + DVec3::splat(margin));
    mesh.skinned_positions(rest)
        .iter()
        .all(|p| p.is_finite() && p.cmpge(lo).all() && p.cmple(hi).all())
}

/// A prop for [`write_scene_glb_with_props`]: boxes moved rigidly by one animated node.
#[derive(Clone, Copy, Debug)]
pub struct GlbProp<'a> {
    /// Name of its node and mesh.
    pub name: &'a str,
    /// Its boxes as `(centre, size)` in its own frame ([`crate::scene::props::prop_parts`]).
    pub parts: &'a [(DVec3, DVec3)],
    /// Base colour (linear RGB) of its material.
    pub color: [f64; 3],
    /// The animation it plays in: the name of the characters' clip it moves with.
    pub animation: &'a str,
    /// Seconds per pose.
    pub frame_time: f64,
    /// Its world pose at every frame of that animation (frame `f` at `f · frame_time`).
    pub poses: &'a [DAffine3],
}

/// Triangles of boxes `(centre, size)`: positions, unit normals and indices.
fn boxes_geometry(parts: &[(DVec3, DVec3)]) -> (Vec<f32>, Vec<f32>, Vec<u32>) {
    let unit = box_mesh();
    let (mut positions, mut normals, mut indices) = (Vec::new(), Vec::new(), Vec::new());
    for (centre, size) in parts {
        let base = (positions.len() / 3) as u32;
        for (p, n) in unit.positions.iter().zip(&unit.normals) {
            let p = *centre + DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) * *size;
            positions.extend([p.x as f32, p.y as f32, p.z as f32]);
            normals.extend_from_slice(n);
        }
        indices.extend(unit.indices.iter().map(|i| base + i));
    }
    (positions, normals, indices)
}

/// A unit box (−0.5 … 0.5 on every axis) as a one-joint skinned mesh: joint 0's matrix places it.
#[must_use]
pub fn box_mesh() -> SkinnedMesh {
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut indices = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = [0.0f32; 3];
            n[axis] = sign;
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let base = positions.len() as u32;
            for (a, b) in [(-0.5f32, -0.5f32), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)] {
                let mut p = [0.0f32; 3];
                p[axis] = 0.5 * sign;
                p[u] = a;
                p[v] = b;
                positions.push(p);
                normals.push(n);
            }
            if sign > 0.0 {
                indices.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
            } else {
                indices.extend([base, base + 2, base + 1, base, base + 3, base + 2]);
            }
        }
    }
    let count = positions.len();
    SkinnedMesh {
        name: "box".into(),
        positions,
        normals,
        joints: vec![[0; 4]; count],
        weights: vec![[1.0, 0.0, 0.0, 0.0]; count],
        indices,
        inverse_bind: vec![DMat4::IDENTITY],
        world_from_node: DMat4::IDENTITY,
        tex_coords: Vec::new(),
        material: None,
    }
}

// ---------------------------------------------------------------------------------------------------
// Mannequin
// ---------------------------------------------------------------------------------------------------

/// Sides of each [`mannequin_mesh`] tube.
const TUBE_SIDES: usize = 8;

/// A simple skinned mesh for a skeleton: an 8-sided tube with flat caps along every bone.
///
/// Bones run from each joint's parent to the joint, and from a joint to its end site, in the skeleton's
/// rest pose (offsets with identity rotations); zero-length bones are skipped. Each tube is rigidly
/// weighted to the bone's upper joint. The tube radius is `radius` metres, or half the bone's length if
/// that is less; a radius that is not a positive number means [`DEFAULT_MANNEQUIN_RADIUS`]. A skeleton
/// without any bone gets one upright tube at the root, so the mesh is never empty.
#[must_use]
pub fn mannequin_mesh(skeleton: &Skeleton, radius: f64) -> SkinnedMesh {
    let radius = if radius.is_finite() && radius > 0.0 {
        radius
    } else {
        DEFAULT_MANNEQUIN_RADIUS
    };
    let mut world: Vec<DVec3> = Vec::with_capacity(skeleton.joint_count());
    for (offset, parent) in skeleton.offsets().iter().zip(skeleton.parents()) {
        let p = parent
            .and_then(|p| world.get(p).copied())
            .unwrap_or(DVec3::ZERO);
        world.push(p + *offset);
    }
    let mut mesh = SkinnedMesh {
        name: "mannequin".to_owned(),
        positions: Vec::new(),
        normals: Vec::new(),
        joints: Vec::new(),
        weights: Vec::new(),
        indices: Vec::new(),
        inverse_bind: world.iter().map(|p| DMat4::from_translation(-*p)).collect(),
        world_from_node: DMat4::IDENTITY,
        tex_coords: Vec::new(),
        material: None,
    };
    for (j, parent) in skeleton.parents().iter().enumerate() {
        if let (Some(p), Some(b)) = (*parent, world.get(j))
            && let Some(a) = world.get(p)
        {
            add_tube(&mut mesh, *a, *b, radius, p);
        }
    }
    for (j, end) in skeleton.end_sites().iter().enumerate() {
        if let (Some(e), Some(a)) = (end, world.get(j)) {
            add_tube(&mut mesh, *a, *a + *e, radius, j);
        }
    }
    if mesh.positions.is_empty() {
        let a = world.first().copied().unwrap_or(DVec3::ZERO);
        add_tube(&mut mesh, a, a + DVec3::Y * (2.0 * radius), radius, 0);
    }
    mesh
}

fn add_tube(mesh: &mut SkinnedMesh, a: DVec3, b: DVec3, radius: f64, joint: usize) {
    let axis = b - a;
    let length = axis.length();
    if !(length > 1e-9 && length.is_finite()) {
        return;
    }
    let d = axis / length;
    let r = radius.min(0.5 * length);
    let helper = if d.y.abs() < 0.9 { DVec3::Y } else { DVec3::X };
    let u = d.cross(helper).normalize();
    let v = d.cross(u);
    let joint = u16::try_from(joint).unwrap_or(0);
    let ring: Vec<DVec3> = (0..TUBE_SIDES)
        .map(|k| {
            let angle = k as f64 * std::f64::consts::TAU / TUBE_SIDES as f64;
            u * angle.cos() + v * angle.sin()
        })
        .collect();
    let first = mesh.positions.len() as u32;
    let mut push = |p: DVec3, n: DVec3| {
        mesh.positions.push([p.x as f32, p.y as f32, p.z as f32]);
        mesh.normals.push([n.x as f32, n.y as f32, n.z as f32]);
        mesh.joints.push([joint, 0, 0, 0]);
        mesh.weights.push([1.0, 0.0, 0.0, 0.0]);
    };
    // Side: ring at a (first .. first+8), ring at b (first+8 .. first+16), radial normals.
    for dir in &ring {
        push(a + *dir * r, *dir);
    }
    for dir in &ring {
        push(b + *dir * r, *dir);
    }
    // Caps: centre then ring, at a (normal -d) and at b (normal +d).
    push(a, -d);
    for dir in &ring {
        push(a + *dir * r, -d);
    }
    push(b, d);
    for dir in &ring {
        push(b + *dir * r, d);
    }
    let s = TUBE_SIDES as u32;
    let (side_a, side_b, cap_a, cap_b) = (first, first + s, first + 2 * s, first + 3 * s + 1);
    for k in 0..s {
        let k1 = (k + 1) % s;
        mesh.indices.extend_from_slice(&[
            side_a + k,
            side_a + k1,
            side_b + k1,
            side_a + k,
            side_b + k1,
            side_b + k,
        ]);
        mesh.indices
            .extend_from_slice(&[cap_a, cap_a + 1 + k1, cap_a + 1 + k]);
        mesh.indices
            .extend_from_slice(&[cap_b, cap_b + 1 + k, cap_b + 1 + k1]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FILE: &str = "fixture.glb";

    fn finish(root: Value, bin: &Bin) -> Vec<u8> {
        finish_with(root, bin, |_| {})
    }

    /// Adds asset, accessors, views and buffer to `root`, lets `mutate` spoil it, and packs a GLB.
    fn finish_with(mut root: Value, bin: &Bin, mutate: impl FnOnce(&mut Value)) -> Vec<u8> {
        root["asset"] = json!({ "version": "2.0" });
        if !bin.bytes.is_empty() {
            root["accessors"] = json!(bin.accessors);
            root["bufferViews"] = json!(bin.views);
            root["buffers"] = json!([{ "byteLength": bin.bytes.len() }]);
        }
        mutate(&mut root);
        assemble_glb(&root, &bin.bytes).unwrap()
    }

    fn read(bytes: &[u8], fps: f64) -> Result<GltfImport, MotionError> {
        read_slice(
            bytes,
            FILE,
            None,
            &GltfOptions {
                fps,
                ..Default::default()
            },
        )
    }

    fn quat(q: DQuat) -> Vec<f32> {
        q.to_array().iter().map(|v| *v as f32).collect()
    }

    /// Two joints: `hips` (node 0) above `knee` (node 1). Animation 0 moves the knee's translation with
    /// a CUBICSPLINE sampler over keys at 0 s and 2 s, and turns the hips with a STEP sampler over keys
    /// at 0 s and 1 s. Animation 1 turns the hips with LINEAR interpolation between quaternions of opposite sign.
    fn fixture(mutate: impl FnOnce(&mut Value)) -> Vec<u8> {
        fixture_with([0.0, 1.0], mutate)
    }

    /// [`fixture`] with the STEP sampler's key times given.
    fn fixture_with(step_key_times: [f32; 2], mutate: impl FnOnce(&mut Value)) -> Vec<u8> {
        let mut bin = Bin::default();
        let ibm: Vec<f32> = [
            DMat4::from_translation(DVec3::new(0.0, -1.0, 0.0)),
            DMat4::from_translation(DVec3::new(0.0, -0.5, 0.0)),
        ]
        .iter()
        .flat_map(|m| m.to_cols_array().map(|v| v as f32))
        .collect();
        let ibm = bin.floats(&ibm, "MAT4", None, false);
        let cubic_times = bin.floats(&[0.0, 2.0], "SCALAR", None, true);
        let cubic = bin.floats(
            &[
                9.0, 9.0, 9.0, // in-tangent of key 0 (unused)
                0.0, 0.0, 0.0, // value 0
                1.0, 0.0, 0.0, // out-tangent 0
                0.0, 1.0, 0.0, // in-tangent 1
                1.0, 1.0, 0.0, // value 1
                9.0, 9.0, 9.0, // out-tangent of key 1 (unused)
            ],
            "VEC3",
            None,
            false,
        );
        let step_times = bin.floats(&step_key_times, "SCALAR", None, false);
        let mut step = quat(DQuat::IDENTITY);
        step.extend(quat(DQuat::from_rotation_y(1.0)));
        let step = bin.floats(&step, "VEC4", None, false);
        let mut lin = quat(DQuat::from_rotation_z(0.2));
        lin.extend(quat(-DQuat::from_rotation_z(0.4)));
        let lin = bin.floats(&lin, "VEC4", None, false);
        let root = json!({
            "scene": 0,
            "scenes": [{ "nodes": [0] }],
            "nodes": [
                { "name": "hips", "translation": [0.0, 1.0, 0.0], "children": [1] },
                { "name": "knee", "translation": [0.0, -0.5, 0.0] },
            ],
            "skins": [{ "joints": [0, 1], "inverseBindMatrices": ibm }],
            "animations": [
                {
                    "name": "kick",
                    "samplers": [
                        { "input": cubic_times, "output": cubic, "interpolation": "CUBICSPLINE" },
                        { "input": step_times, "output": step, "interpolation": "STEP" },
                    ],
                    "channels": [
                        { "sampler": 0, "target": { "node": 1, "path": "translation" } },
                        { "sampler": 1, "target": { "node": 0, "path": "rotation" } },
                    ],
                },
                {
                    "samplers": [{ "input": step_times, "output": lin }],
                    "channels": [{ "sampler": 0, "target": { "node": 0, "path": "rotation" } }],
                },
            ],
        });
        finish_with(root, &bin, mutate)
    }

    #[test]
    fn cubic_spline_is_hermite_with_tangents_times_the_key_interval() {
        let imp = read(&fixture(|_| {}), 4.0).unwrap();
        let (name, clip) = &imp.clips[0];
        assert_eq!(name, "kick");
        assert_eq!(clip.frame_count(), 9, "0 s to 2 s at 4 fps");
        let dt = 2.0;
        let (v0, b0, a1, v1) = (DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(1.0, 1.0, 0.0));
        for f in 0..9 {
            let s = f as f64 * 0.25 / dt;
            let (s2, s3) = (s * s, s * s * s);
            let expected = (2.0 * s3 - 3.0 * s2 + 1.0) * v0
                + (s3 - 2.0 * s2 + s) * dt * b0
                + (-2.0 * s3 + 3.0 * s2) * v1
                + (s3 - s2) * dt * a1;
            let got = clip.translations(f)[1];
            assert!(
                (got - expected).length() < 1e-6,
                "frame {f}: {got} vs {expected}"
            );
        }
    }

    #[test]
    fn step_holds_each_key_until_the_next() {
        let imp = read(&fixture(|_| {}), 4.0).unwrap();
        let clip = &imp.clips[0].1;
        let turned = DQuat::from_rotation_y(1.0);
        for (f, expected) in [
            (0, DQuat::IDENTITY),
            (3, DQuat::IDENTITY),
            (4, turned),
            (8, turned),
        ] {
            let got = clip.rotations(f)[0];
            assert!(got.angle_between(expected) < 1e-6, "frame {f}: {got}");
        }
        // The hips keep their rest translation: no channel moves it.
        assert!((clip.translations(5)[0] - DVec3::Y).length() < 1e-12);
    }

    #[test]
    fn linear_rotation_takes_the_short_way_and_unnamed_animations_are_numbered() {
        let imp = read(&fixture(|_| {}), 2.0).unwrap();
        let (name, clip) = &imp.clips[1];
        assert_eq!(name, "animation 1");
        assert_eq!(clip.frame_count(), 3);
        let mid = clip.rotations(1)[0];
        assert!(
            mid.angle_between(DQuat::from_rotation_z(0.3)) < 1e-6,
            "{mid}"
        );
    }

    #[test]
    fn bad_accessors_and_views_are_errors_naming_them() {
        type Spoil = Box<dyn FnOnce(&mut Value)>;
        let cases: Vec<(Spoil, &str)> = vec![
            (
                Box::new(|r| r["accessors"][2]["count"] = json!(7)),
                "accessor 2",
            ),
            (
                Box::new(|r| r["accessors"][2]["byteOffset"] = json!(4)),
                "need 76 bytes, but buffer view 2 has byteLength 72",
            ),
            (
                Box::new(|r| r["bufferViews"][3]["byteLength"] = json!(1000)),
                "buffer view 3 (byteOffset",
            ),
            (
                Box::new(|r| r["accessors"][2]["count"] = json!(3)),
                "accessor 2 (animation 0 channel 0 output) has 3 elements, but 2 CubicSpline keys need 6",
            ),
            (
                Box::new(|r| r["accessors"][0]["type"] = json!("VEC4")),
                "accessor 0 (inverse bind matrices of skin 0) has type Vec4",
            ),
            (
                Box::new(|r| r["accessors"][0]["count"] = json!(1)),
                "accessor 0 (inverse bind matrices of skin 0) has 1 matrices for 2 joints",
            ),
            (
                Box::new(|r| {
                    r["accessors"][2]["type"] = json!("VEC4");
                    r["accessors"][2]["count"] = json!(4);
                }),
                "accessor 2 (animation 0 channel 0 output) has type Vec4",
            ),
            (
                Box::new(|r| r["accessors"][1]["bufferView"] = json!(99)),
                "accessors[1].bufferView",
            ),
            (
                Box::new(|r| r["nodes"][1]["children"] = json!([0])),
                "the node hierarchy has a cycle through node 0",
            ),
            (
                Box::new(|r| {
                    if let Some(nodes) = r["nodes"].as_array_mut() {
                        nodes.push(json!({ "children": [1] }));
                    }
                }),
                "node 1 is a child of both node 0 and node 2",
            ),
            (
                Box::new(|r| r["skins"][0]["joints"] = json!([0, 0])),
                "skin 0 lists node 0 twice",
            ),
            (Box::new(|r| r["skins"] = json!([])), "no skin"),
            (
                Box::new(|r| {
                    if let Some(acc) = r["accessors"][1].as_object_mut() {
                        acc.remove("bufferView");
                        acc.insert("count".into(), json!(1_000_000_000u64));
                        acc.insert(
                            "sparse".into(),
                            json!({
                                "count": 1,
                                "indices": { "bufferView": 1, "componentType": 5125 },
                                "values": { "bufferView": 1 },
                            }),
                        );
                    }
                }),
                "accessor 1 (animation 0 channel 0 input): count 1000000000 without a buffer view is too large",
            ),
            (
                Box::new(|r| r["buffers"] = json!([{ "byteLength": 100_000 }])),
                "buffer 0 declares byteLength 100000",
            ),
        ];
        for (mutate, expected) in cases {
            let bytes = fixture(mutate);
            let err = std::panic::catch_unwind(|| read(&bytes, 30.0))
                .expect("no panic")
                .expect_err(expected)
                .to_string();
            assert!(err.starts_with(FILE), "{err}");
            assert!(err.contains(expected), "expected \"{expected}\" in: {err}");
        }
    }

    #[test]
    fn decreasing_key_times_and_bad_joint_indices_are_errors() {
        let err = read(&fixture_with([1.0, 0.0], |_| {}), 30.0)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("accessor 3 (animation 0 channel 1 input): key times decrease at key 1"),
            "{err}"
        );

        // A vertex naming joint 5 of a 2-joint skin.
        let mut bin = Bin::default();
        let pos = bin.floats(
            &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
            "VEC3",
            Some(ARRAY_BUFFER),
            true,
        );
        let joints = bin.u16s(
            &[0, 0, 0, 0, 1, 0, 0, 0, 5, 0, 0, 0],
            "VEC4",
            Some(ARRAY_BUFFER),
        );
        let weights = bin.floats(
            &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            "VEC4",
            Some(ARRAY_BUFFER),
            false,
        );
        let root = json!({
            "nodes": [
                { "name": "a", "children": [1] },
                { "name": "b", "translation": [0.0, 1.0, 0.0] },
                { "mesh": 0, "skin": 0 },
            ],
            "skins": [{ "joints": [0, 1] }],
            "meshes": [{ "primitives": [{ "attributes": { "POSITION": pos, "JOINTS_0": joints, "WEIGHTS_0": weights } }] }],
        });
        let err = read(&finish(root, &bin), 30.0).unwrap_err().to_string();
        assert!(
            err.contains("accessor 1 (JOINTS_0 of mesh 0 primitive 0): vertex 2 uses joint 5"),
            "{err}"
        );
    }

    /// A Z-up parent (rotated -90° about X) scaled by 2 holds two root joints; the skin lists a child
    /// before its parent. One triangle is bound rigidly to the tip in the file's rest pose.
    fn two_roots() -> Vec<u8> {
        let mut bin = Bin::default();
        let a = DAffine3::from_scale_rotation_translation(
            DVec3::splat(2.0),
            DQuat::from_rotation_x(-std::f64::consts::FRAC_PI_2),
            DVec3::ZERO,
        );
        let tip_world = a
            * DAffine3::from_translation(DVec3::new(-1.0, 0.0, 0.0))
            * DAffine3::from_translation(DVec3::Z);
        let ibm: Vec<f32> = [tip_world.inverse(), a.inverse(), a.inverse()]
            .iter()
            .flat_map(|m| DMat4::from(*m).to_cols_array().map(|v| v as f32))
            .collect();
        let ibm = bin.floats(&ibm, "MAT4", None, false);
        let pos = bin.floats(
            &[-2.0, 2.0, 0.0, -1.5, 2.0, 0.0, -2.0, 2.5, 0.0],
            "VEC3",
            Some(ARRAY_BUFFER),
            true,
        );
        let joints = bin.u16s(&[0; 12], "VEC4", Some(ARRAY_BUFFER));
        let weights = bin.floats(
            &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0],
            "VEC4",
            Some(ARRAY_BUFFER),
            false,
        );
        let q = DQuat::from_rotation_x(-std::f64::consts::FRAC_PI_2);
        let root = json!({
            "scene": 0,
            "scenes": [{ "nodes": [0, 4] }],
            "nodes": [
                { "name": "Z_UP", "rotation": [q.x, q.y, q.z, q.w], "scale": [2.0, 2.0, 2.0], "children": [1, 2] },
                { "name": "left", "translation": [1.0, 0.0, 0.0] },
                { "name": "right", "translation": [-1.0, 0.0, 0.0], "children": [3] },
                { "name": "tip", "translation": [0.0, 0.0, 1.0], "children": [5] },
                { "name": "skinned", "mesh": 0, "skin": 0 },
                { "name": "tip_end", "translation": [0.0, 0.0, 0.5] },
            ],
            "skins": [{ "joints": [3, 1, 2], "inverseBindMatrices": ibm }],
            "meshes": [{ "primitives": [{ "attributes": { "POSITION": pos, "JOINTS_0": joints, "WEIGHTS_0": weights } }] }],
        });
        finish(root, &bin)
    }

    #[test]
    fn several_roots_get_a_synthetic_root_and_ancestors_are_baked() {
        let imp = read(&two_roots(), 30.0).unwrap();
        let s = &imp.skeleton;
        assert_eq!(s.names(), ["root", "left", "right", "tip"]);
        assert_eq!(s.parents(), [None, Some(0), Some(0), Some(2)]);
        assert_eq!(imp.joint_nodes, [None, Some(1), Some(2), Some(3)]);
        // The ×2 of Z_UP is pushed into translations: offsets in world metres, no clip scale.
        assert!((s.offsets()[3] - DVec3::new(0.0, 0.0, 2.0)).length() < 1e-9);
        assert!((s.end_sites()[3].unwrap() - DVec3::new(0.0, 0.0, 1.0)).length() < 1e-9);
        assert!(imp.rest_pose.scales(0).is_none());
        let mut p = Vec::new();
        imp.rest_pose.world_positions(s, 0, &mut p);
        for (got, expected) in p.iter().zip([
            DVec3::ZERO,
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::new(-2.0, 0.0, 0.0),
            DVec3::new(-2.0, 2.0, 0.0),
        ]) {
            assert!((*got - expected).length() < 1e-6, "{got} vs {expected}");
        }
        // Skinning with our world transforms reproduces the file's bind-pose vertices.
        let mesh = &imp.meshes[0];
        assert_eq!(mesh.joints[0][0], 3, "skin joint 0 (node 3) is our joint 3");
        assert!(
            (mesh.weights[2][0] - 1.0).abs() < 1e-7,
            "weights normalised"
        );
        let mut w = Vec::new();
        imp.rest_pose.world_transforms(s, 0, &mut w);
        for (got, expected) in mesh.skinned_positions(&w).iter().zip(&mesh.positions) {
            let expected = DVec3::new(
                f64::from(expected[0]),
                f64::from(expected[1]),
                f64::from(expected[2]),
            );
            assert!((*got - expected).length() < 1e-6, "{got} vs {expected}");
        }
        assert!(
            mesh.normals.iter().all(|n| (n[2].abs() - 1.0).abs() < 1e-6),
            "computed normals"
        );
    }

    #[test]
    fn a_long_chain_listed_child_first_is_reordered_in_linear_time() {
        let n = 20_000;
        let nodes: Vec<Value> = (0..n)
            .map(|i| {
                let mut node = json!({ "name": format!("j{i}"), "translation": [0.0, 0.01, 0.0] });
                if i + 1 < n {
                    node["children"] = json!([i + 1]);
                }
                node
            })
            .collect();
        let root = json!({
            "nodes": nodes,
            "skins": [{ "joints": (0..n).rev().collect::<Vec<_>>() }],
        });
        let imp = read(&finish(root, &Bin::default()), 30.0).unwrap();
        assert_eq!(imp.skeleton.joint_count(), n);
        assert_eq!(imp.skeleton.names()[0], "j0");
        assert_eq!(imp.skeleton.parents()[n - 1], Some(n - 2));
        let mut p = Vec::new();
        imp.rest_pose.world_positions(&imp.skeleton, 0, &mut p);
        assert!(
            (p[n - 1].y - 0.01 * n as f64).abs() < 1e-4,
            "f32 offsets summed"
        );
    }

    #[test]
    fn glb_round_trip_keeps_scales_names_and_positions() {
        let skel = Skeleton::new(
            vec!["hips".into(), "spine".into(), "head".into()],
            vec![None, Some(0), Some(1)],
            vec![
                DVec3::new(0.0, 1.0, 0.0),
                DVec3::new(0.0, 0.3, 0.0),
                DVec3::new(0.0, 0.4, 0.0),
            ],
            vec![None, None, Some(DVec3::new(0.0, 0.1, 0.0))],
        )
        .unwrap();
        let frames = 5;
        let mut clip = Clip::rest(&skel, frames, 0.1);
        let mut scales = Vec::new();
        for f in 0..frames {
            let x = f as f64;
            clip.translations_mut(f)[0] = DVec3::new(0.1 * x, 1.0, 0.0);
            clip.rotations_mut(f)[1] = DQuat::from_rotation_z(0.3 * x);
            // A quaternion sign flip between frames must not change anything.
            if f % 2 == 1 {
                clip.rotations_mut(f)[2] = -DQuat::from_rotation_x(0.1 * x);
            } else {
                clip.rotations_mut(f)[2] = DQuat::from_rotation_x(0.1 * x);
            }
            scales.extend([DVec3::ONE, DVec3::splat(1.0 + 0.1 * x), DVec3::ONE]);
        }
        let clip = Clip::new(
            0.1,
            3,
            (0..frames)
                .flat_map(|f| clip.translations(f).to_vec())
                .collect(),
            (0..frames)
                .flat_map(|f| clip.rotations(f).to_vec())
                .collect(),
            Some(scales),
        )
        .unwrap();
        let mesh = mannequin_mesh(&skel, 0.05);
        let clips = vec![("bend".to_owned(), clip.clone())];
        let bytes = write_glb(&skel, &clips, Some(&mesh)).unwrap();
        let back = read(&bytes, 10.0).unwrap();
        assert_eq!(back.name, "character");
        assert_eq!(back.skeleton.names(), skel.names());
        assert_eq!(back.clips[0].0, "bend");
        let got = &back.clips[0].1;
        assert_eq!(got.frame_count(), frames);
        assert!(got.scales(2).is_some(), "scales kept");
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for f in 0..frames {
            clip.world_positions(&skel, f, &mut a);
            got.world_positions(&back.skeleton, f, &mut b);
            for (p, q) in a.iter().zip(&b) {
                assert!((*p - *q).length() < 1e-5, "frame {f}: {p} vs {q}");
            }
        }
        assert_eq!(back.meshes.len(), 1);
        assert_eq!(back.meshes[0].vertex_count(), mesh.vertex_count());
    }

    #[test]
    fn mannequin_is_closed_tubes_rigidly_bound_in_the_rest_pose() {
        let skel = Skeleton::new(
            vec!["a".into(), "b".into(), "c".into(), "d".into()],
            vec![None, Some(0), Some(1), Some(1)],
            vec![
                DVec3::ZERO,
                DVec3::new(0.0, 0.5, 0.0),
                DVec3::ZERO,
                DVec3::new(0.3, 0.0, 0.0),
            ],
            vec![None, None, None, Some(DVec3::new(0.2, 0.0, 0.0))],
        )
        .unwrap();
        let mesh = mannequin_mesh(&skel, f64::NAN);
        // Bones a→b, b→d and d→end site; b→c has zero length.
        assert_eq!(mesh.vertex_count(), 3 * 34);
        assert_eq!(mesh.triangle_count(), 3 * 32);
        assert_eq!(mesh.inverse_bind.len(), 4);
        assert!(
            mesh.joints
                .iter()
                .all(|j| j[0] == 0 || j[0] == 1 || j[0] == 3)
        );
        // In the rest pose skinning is the identity.
        let rest = Clip::rest(&skel, 1, 0.1);
        let mut w = Vec::new();
        rest.world_transforms(&skel, 0, &mut w);
        for (p, q) in mesh.skinned_positions(&w).iter().zip(&mesh.positions) {
            assert!(
                (p.as_vec3()
                    .to_array()
                    .iter()
                    .zip(q)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f32::max))
                    < 1e-6
            );
        }
        // Triangles face outwards: the normal of each triangle agrees with its vertices' normals.
        for tri in mesh.indices.chunks_exact(3) {
            let v = |i: u32| DVec3::from_array(mesh.positions[i as usize].map(f64::from));
            let n = (v(tri[1]) - v(tri[0])).cross(v(tri[2]) - v(tri[0]));
            let vn = DVec3::from_array(mesh.normals[tri[0] as usize].map(f64::from));
            assert!(n.dot(vn) > 0.0, "triangle {tri:?} faces inwards");
        }
        // A lone root still gets a mesh.
        let lone =
            Skeleton::new(vec!["r".into()], vec![None], vec![DVec3::ZERO], vec![None]).unwrap();
        assert_eq!(mannequin_mesh(&lone, 0.02).vertex_count(), 34);
    }

    #[test]
    fn gltf_json_with_data_uri_and_external_buffers() {
        let glb = fixture(|_| {});
        // Split the GLB back into its JSON and BIN chunks.
        let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
        let mut root: Value = serde_json::from_slice(&glb[20..20 + json_len]).unwrap();
        let bin = &glb[20 + json_len + 8..];
        root["buffers"][0]["uri"] = json!(format!(
            "data:application/octet-stream;base64,{}",
            encode_base64(bin)
        ));
        let text = serde_json::to_vec(&root).unwrap();
        let imp = read_slice(&text, "inline.gltf", None, &GltfOptions::default()).unwrap();
        assert_eq!(imp.clips.len(), 2);

        let dir = tempfile::tempdir().unwrap();
        root["buffers"][0]["uri"] = json!("my%20data.bin");
        std::fs::write(dir.path().join("my data.bin"), bin).unwrap();
        let path = dir.path().join("external.gltf");
        std::fs::write(&path, serde_json::to_vec(&root).unwrap()).unwrap();
        let imp = read_file(&path, &GltfOptions::default()).unwrap();
        assert_eq!(imp.clips.len(), 2);
        let err = read_slice(
            &serde_json::to_vec(&root).unwrap(),
            "mem.gltf",
            None,
            &GltfOptions::default(),
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("mem.gltf: buffer 0: external URI"), "{err}");
        std::fs::remove_file(dir.path().join("my data.bin")).unwrap();
        let err = read_file(&path, &GltfOptions::default())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("external.gltf: buffer 0: cannot read"),
            "{err}"
        );
    }

    fn encode_base64(bytes: &[u8]) -> String {
        const ALPHABET: &[u8; 64] =
            b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        let mut out = String::new();
        for chunk in bytes.chunks(3) {
            let b = [
                chunk[0],
                *chunk.get(1).unwrap_or(&0),
                *chunk.get(2).unwrap_or(&0),
            ];
            let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
            for k in 0..4 {
                if k <= chunk.len() {
                    out.push(char::from(ALPHABET[((n >> (18 - 6 * k)) & 63) as usize]));
                } else {
                    out.push('=');
                }
            }
        }
        out
    }

    #[test]
    fn base64_and_percent_decoding() {
        for text in [
            &b""[..],
            b"f",
            b"fo",
            b"foo",
            b"foob",
            b"\x00\xff\x10binary",
        ] {
            assert_eq!(decode_base64(&encode_base64(text)).unwrap(), text);
        }
        assert!(decode_base64("ab$c").is_none());
        assert_eq!(percent_decode("a%20b").unwrap(), b"a b");
        assert!(percent_decode("a%2").is_none());
    }

    #[test]
    fn garbage_and_bad_options_are_errors() {
        assert!(
            read(b"glTF\x02\x00\x00\x00\xff\xff\xff\xff", 30.0)
                .unwrap_err()
                .to_string()
                .starts_with(FILE)
        );
        assert!(read(b"{ not json", 30.0).is_err());
        assert!(read(&fixture(|_| {}), 0.0).is_err());
        let err = read_slice(
            &fixture(|_| {}),
            FILE,
            None,
            &GltfOptions {
                fps: 30.0,
                skin: Some(3),
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(
            err.to_string()
                .contains("skin 3 asked for, but the file has 1 skins"),
            "{err}"
        );
    }
}
