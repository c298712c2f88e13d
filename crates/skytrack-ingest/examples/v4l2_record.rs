//! Records a session from a real V4L2 camera, for a bug report or a regression test: what the
//! device offered, what it negotiated and every buffer as delivered (flagged and short ones
//! included), replayable on any machine through `RecordedDevice`.
//!
//! ```text
//! cargo run -p skytrack-ingest --example v4l2_record -- /dev/video0 out.v4l2session 60 [WxH]
//! ```
//!
//! Without `WxH` the device's current size is used, as `skytrack run --v4l2` does without
//! `--v4l2-size`.

#[cfg(target_os = "linux")]
fn main() -> anyhow::Result<()> {
    use anyhow::{Context, bail};
    use skytrack_ingest::record_session_at;

    const USAGE: &str = "usage: v4l2_record DEVICE OUT.v4l2session FRAMES [WxH]";
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (device, out, frames, size) = match args.as_slice() {
        [device, out, frames] => (device, out, frames, None),
        [device, out, frames, size] => (device, out, frames, Some(size)),
        _ => bail!(USAGE),
    };
    let frames: u64 = frames.parse().ok().filter(|&n| n > 0).with_context(|| {
        format!("FRAMES must be a whole number above 0, not {frames:?}\n{USAGE}")
    })?;
    let size = size
        .map(|s| {
            s.split_once('x')
                .and_then(|(w, h)| Some((w.parse::<u32>().ok()?, h.parse::<u32>().ok()?)))
                .with_context(|| format!("size must be WxH such as 1920x1080, not {s:?}"))
        })
        .transpose()?;
    let summary = record_session_at(device, out, frames, size)
        .with_context(|| format!("recording {device} into {out}"))?;
    let f = summary.header.negotiated;
    let fourcc = |c: [u8; 4]| String::from_utf8_lossy(&c).into_owned();
    println!(
        "{}: {} buffers ({} flagged corrupt, {} bytes) of {}x{} {} ({} bytes per line); offered {}",
        summary.path.display(),
        summary.buffers,
        summary.flagged,
        summary.bytes,
        f.width,
        f.height,
        fourcc(f.fourcc),
        f.bytes_per_line,
        summary
            .header
            .offered
            .iter()
            .map(|&c| fourcc(c))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

#[cfg(not(target_os = "linux"))]
fn main() -> anyhow::Result<()> {
    anyhow::bail!("V4L2 is Linux only")
}
