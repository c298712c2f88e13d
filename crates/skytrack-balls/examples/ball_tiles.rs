//! Renders training (or held-out) tiles for the ball detector with exact box labels:
//! `cargo run --release -p skytrack-balls --example ball_tiles -- OUT_DIR COUNT SEED [SIZE [SHRINK]]`.
//!
//! With `SHRINK` > 1 each tile is rendered at `SHRINK` x its side through a window of the camera
//! at (about) its full resolution and then area-averaged down, exactly as the stage's whole-frame
//! pass shrinks a frame (`Region::whole`), so that the detector also learns balls as that pass
//! sees them: resampled after the sensor's noise, Bayer and JPEG round trips, not rendered small.
//!
//! Each tile is its own tiny scene seen through a window of the thesis camera (principal point
//! shifted, focal length scaled), so the lens distortion, the ball sizes (about 10-60 px), motion
//! blur, occlusion by robot bodies, shadows, lighting, noise and the Bayer/JPEG round trips vary
//! per tile. A third of the tiles hold no ball but confusers: line crossings, robots' feet,
//! bright spots, flat discs and stickers of the balls' colours and sizes.
//! Labels (`labels.jsonl`): per tile its file and per ball `[x0, y0, x1, y1, visible, inside]`:
//! the box of the sphere's projected silhouette (ROS pixel convention, pixel centres at
//! integers, edges at +-0.5), the visible fraction of the unoccluded silhouette and the
//! fraction of the silhouette that lies inside the tile.

#[path = "../tests/support/ball_tiles.rs"]
mod ball_tiles;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, out, count, seed, rest @ ..] = args.as_slice() else {
        return Err("usage: ball_tiles OUT_DIR COUNT SEED [SIZE [SHRINK]]".into());
    };
    let count: u32 = count.parse()?;
    let seed: u64 = seed.parse()?;
    let size: u32 = rest.first().map(|s| s.parse()).transpose()?.unwrap_or(128);
    let shrink: u32 = rest.get(1).map(|s| s.parse()).transpose()?.unwrap_or(1);
    ball_tiles::render_tiles(std::path::Path::new(out), count, seed, size, shrink)
}
