//! Bytes → scene JSON; what parses serialises and parses again to the same scene.
#![no_main]

use libfuzzer_sys::fuzz_target;
use motion_core::scene::Scene;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(scene) = Scene::from_json(text, "fuzz.json") else {
        return;
    };
    let json = scene.to_json().expect("a parsed scene serialises");
    match Scene::from_json(&json, "fuzz-again.json") {
        Ok(again) => assert_eq!(again, scene, "round trip changed the scene:\n{json}"),
        Err(e) => panic!("serialised scene does not parse again: {e}\n{json}"),
    }
});
