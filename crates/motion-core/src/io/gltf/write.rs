//! Writing GLB: characters with their skins, meshes and clips, and props, into one binary glTF.

#![allow(clippy::wildcard_imports)]

use super::*;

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

pub(super) const FLOAT: u32 = 5126;
pub(super) const UNSIGNED_SHORT: u32 = 5123;
pub(super) const UNSIGNED_INT: u32 = 5125;
pub(super) const ARRAY_BUFFER: u32 = 34_962;
pub(super) const ELEMENT_ARRAY_BUFFER: u32 = 34_963;
pub(super) const GLB_MAGIC: &[u8; 4] = b"glTF";
pub(super) const CHUNK_JSON: u32 = 0x4E4F_534A;
pub(super) const CHUNK_BIN: u32 = 0x004E_4942;

/// The binary chunk being built, with its buffer views and accessors.
#[derive(Default)]
pub(super) struct Bin {
    pub(super) bytes: Vec<u8>,
    pub(super) views: Vec<Value>,
    pub(super) accessors: Vec<Value>,
}

pub(super) fn components(ty: &str) -> usize {
    match ty {
        "VEC2" => 2,
        "VEC3" => 3,
        "VEC4" => 4,
        "MAT4" => 16,
        _ => 1,
    }
}

impl Bin {
    pub(super) fn view(&mut self, data: &[u8], target: Option<u32>) -> usize {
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

    pub(super) fn accessor(
        &mut self,
        view: usize,
        component_type: u32,
        count: usize,
        ty: &str,
    ) -> usize {
        self.accessors.push(json!({
            "bufferView": view,
            "componentType": component_type,
            "count": count,
            "type": ty,
        }));
        self.accessors.len() - 1
    }

    pub(super) fn floats(
        &mut self,
        values: &[f32],
        ty: &str,
        target: Option<u32>,
        min_max: bool,
    ) -> usize {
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

    pub(super) fn u16s(&mut self, values: &[u16], ty: &str, target: Option<u32>) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, target);
        self.accessor(view, UNSIGNED_SHORT, values.len() / components(ty), ty)
    }

    pub(super) fn u32s(&mut self, values: &[u32], ty: &str, target: Option<u32>) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, target);
        self.accessor(view, UNSIGNED_INT, values.len() / components(ty), ty)
    }
}

/// Converts to `f32`, failing on values that do not fit.
pub(super) fn to_f32(
    values: impl IntoIterator<Item = f64>,
    what: &str,
) -> Result<Vec<f32>, MotionError> {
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
pub(super) fn rest_trs(ch: &GlbCharacter<'_>) -> Vec<Trs> {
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

pub(super) fn world_of(skeleton: &Skeleton, local: &[Trs]) -> Vec<DAffine3> {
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

pub(super) fn check_character(ch: &GlbCharacter<'_>) -> Result<(), MotionError> {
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
pub(super) struct LibraryOut {
    materials: Vec<Value>,
    textures: Vec<Value>,
    samplers: Vec<Value>,
    images: Vec<Value>,
    extensions_used: Vec<String>,
    extensions_required: Vec<String>,
}

/// Adds `by` to every texture index of a material: the `index` of each texture reference (an object
/// under a key ending in `Texture`, such as `baseColorTexture` or an extension's `clearcoatTexture`).
pub(super) fn shift_texture_refs(value: &mut Value, by: usize) {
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
pub(super) fn shift_index(value: &mut Value, key: &str, by: usize) {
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

pub(super) fn check_prop(prop: &GlbProp<'_>) -> Result<(), MotionError> {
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
pub(super) fn rebind(mesh: &SkinnedMesh, set: &[DMat4]) -> Option<SkinnedMesh> {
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
pub(super) fn skin_attributes(mesh: &SkinnedMesh) -> (Vec<u16>, Vec<f64>) {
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
pub(super) fn write_clip(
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
pub(super) fn write_prop_track(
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
pub(super) fn assemble_glb(json: &Value, bin: &[u8]) -> Result<Vec<u8>, MotionError> {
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
