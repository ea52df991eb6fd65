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
use std::path::Path;

use glam::{DAffine3, DMat4, DQuat, DVec3, DVec4};
use serde_json::{Value, json};

use crate::body::clip::Clip;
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
#[non_exhaustive]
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

impl GltfOptions {
    /// These options with [`GltfOptions::fps`] set to `value`.
    #[must_use]
    pub fn with_fps(mut self, value: f64) -> Self {
        self.fps = value;
        self
    }

    /// These options with [`GltfOptions::skin`] set to `value`.
    #[must_use]
    pub fn with_skin(mut self, value: Option<usize>) -> Self {
        self.skin = value;
        self
    }

    /// These options with [`GltfOptions::allow_outside_uris`] set to `value`.
    #[must_use]
    pub fn with_allow_outside_uris(mut self, value: bool) -> Self {
        self.allow_outside_uris = value;
        self
    }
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

mod mesh;
#[cfg(feature = "gltf")]
mod read;
mod write;

pub use mesh::*;
#[cfg(feature = "gltf")]
pub use read::*;
pub use write::*;

/// Without the `gltf` feature there is no glTF reader: reading a `.gltf` or `.glb` is an error naming
/// the file (writing GLB works either way).
#[cfg(not(feature = "gltf"))]
pub fn read_file(path: &Path, _options: &GltfOptions) -> Result<GltfImport, MotionError> {
    Err(MotionError::Format {
        file: path.display().to_string(),
        message: "this build reads no glTF or GLB (motion-core's feature `gltf` is off)".into(),
    })
}

#[cfg(test)]
#[cfg(feature = "gltf")]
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
