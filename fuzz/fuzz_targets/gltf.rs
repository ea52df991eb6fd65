//! Bytes → glTF/GLB import, with external buffers resolved in a fixed folder (a buffer file, a
//! subfolder, a link out of it); what imports is written as GLB and must read again.
#![no_main]

use std::path::PathBuf;
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use motion_core::io::gltf::{self, GlbCharacter, GltfOptions};

/// The folder external URIs resolve in: `buffer.bin` (96 bytes), `sub/buffer.bin`, and `out.bin`, a
/// link to a file outside it.
fn base_dir() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let root = std::env::temp_dir().join(format!("troupe-fuzz-gltf-{}", std::process::id()));
        let dir = root.join("model");
        let _ = std::fs::create_dir_all(dir.join("sub"));
        let bytes: Vec<u8> = (0..96u8).collect();
        let _ = std::fs::write(dir.join("buffer.bin"), &bytes);
        let _ = std::fs::write(dir.join("sub").join("buffer.bin"), &bytes);
        let _ = std::fs::write(root.join("secret.bin"), &bytes);
        #[cfg(unix)]
        let _ = std::os::unix::fs::symlink(root.join("secret.bin"), dir.join("out.bin"));
        dir
    })
}

fuzz_target!(|data: &[u8]| {
    let options = GltfOptions::default();
    let Ok(import) = gltf::read_slice(data, "fuzz.glb", Some(base_dir()), &options) else {
        return;
    };
    let Ok(bytes) = gltf::write_scene_glb(&[GlbCharacter::from_import(&import)]) else {
        return;
    };
    match gltf::read_slice(&bytes, "fuzz-again.glb", None, &options) {
        Ok(again) => assert_eq!(again.skeleton.joint_count(), import.skeleton.joint_count()),
        Err(e) => panic!("a written GLB does not read back: {e}"),
    }
});
