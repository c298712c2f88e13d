//! Renders one frame of a scene to a PNG: `cargo run --release -p skytrack-synth --example preview -- SCENE FRAME OUT.png [SCALE]`.
//! The previews in docs/SYNTHETIC.md come from here (SCALE 4 shrinks them for the docs).

use std::time::Instant;

use skytrack_image::{CompressedFormat, Image8, encode_compressed};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, scene, frame, out, rest @ ..] = args.as_slice() else {
        return Err("usage: preview SCENE FRAME OUT.png [SCALE]".into());
    };
    let scale: usize = rest.first().map(|s| s.parse()).transpose()?.unwrap_or(1);
    let scene = skytrack_synth::build_scene(scene, 1, None)?;
    let frame: u32 = frame.parse()?;
    let start = Instant::now();
    let mut render = skytrack_synth::render_frame(&scene, 0, frame)?;
    let rendered = start.elapsed();
    let image = scene
        .effects
        .apply(render.width, render.height, &mut render.rgb, 1)?;
    eprintln!(
        "rendered {}x{} in {:.2} s (+ effects {:.2} s)",
        render.width,
        render.height,
        rendered.as_secs_f64(),
        start.elapsed().as_secs_f64() - rendered.as_secs_f64()
    );
    for v in &render.visibility {
        eprintln!(
            "  {}: {}/{} pixels visible",
            v.frame_name, v.visible_pixels, v.unoccluded_pixels
        );
    }
    let image = if scale > 1 {
        shrink(&image, scale)?
    } else {
        image
    };
    let png = encode_compressed(&image, CompressedFormat::Png)?;
    std::fs::write(out, png.data)?;
    Ok(())
}

fn shrink(image: &Image8, s: usize) -> Result<Image8, Box<dyn std::error::Error>> {
    let (w, h) = (image.width() as usize / s, image.height() as usize / s);
    let mut out = vec![0u8; w * h * 3];
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                let mut acc = 0u32;
                for dy in 0..s {
                    acc += (0..s)
                        .map(|dx| image.pixel((x * s + dx) as u32, (y * s + dy) as u32)[c] as u32)
                        .sum::<u32>();
                }
                out[(y * w + x) * 3 + c] = (acc / (s * s) as u32) as u8;
            }
        }
    }
    Ok(Image8::from_vec(w as u32, h as u32, 3, out)?)
}
