//! Prints a clip's foot heights and detected contacts as CSV, for plotting by eye:
//! `cargo run --example contacts_csv -- FILE.bvh [FPS] > contacts.csv`.
#![allow(clippy::print_stdout)] // the CSV goes to standard output

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let file = args.next().ok_or("usage: contacts_csv FILE.bvh [FPS]")?;
    let fps = args.next().map(|s| s.parse::<f64>()).transpose()?;
    let imp = motion_core::io::bvh::read_file(
        std::path::Path::new(&file),
        &motion_core::io::bvh::BvhOptions::default().with_fps(fps),
    )?;
    let clip = imp.clip.resampled(1.0 / 30.0)?;
    let c = motion_core::body::contact::detect(
        &imp.skeleton,
        &clip,
        &motion_core::body::contact::ContactOptions::default(),
    );
    let ankles = motion_core::body::contact::ankles(&imp.skeleton).ok_or("no feet")?;
    println!(
        "frame,left_ankle_y,right_ankle_y,left_planted,right_planted,left_heel,left_toe,right_heel,right_toe,leg"
    );
    let mut world = Vec::new();
    for f in 0..clip.frame_count() {
        clip.world_positions(&imp.skeleton, f, &mut world);
        println!(
            "{f},{:.4},{:.4},{},{},{},{},{},{},{:.3}",
            world[ankles[0]].y,
            world[ankles[1]].y,
            u8::from(c.planted[0][f]),
            u8::from(c.planted[1][f]),
            u8::from(c.heel[0][f]),
            u8::from(c.toe[0][f]),
            u8::from(c.heel[1][f]),
            u8::from(c.toe[1][f]),
            c.leg_length
        );
    }
    Ok(())
}
