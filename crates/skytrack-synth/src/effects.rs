//! What the sensor does to the light: illumination gradient, vignetting, defocus, noise, and the
//! lossy transports (JPEG, Bayer) a real camera's images go through.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use skytrack_image::{CompressedFormat, Image8, Target};

use crate::SynthError;

/// The camera's optics and sensor, applied to a render by [`SensorEffects::apply`] (motion
/// blur, set by `exposure_s` and `subframes`, is applied by the renderer).
#[derive(Debug, Clone, PartialEq)]
pub struct SensorEffects {
    /// Exposure time in seconds; moving objects blur over it (0 = no motion blur).
    pub exposure_s: f64,
    /// Sub-frames averaged over the exposure.
    pub subframes: u32,
    /// Overall brightness: 8-bit level = 255 * gain * radiance.
    pub gain: f64,
    /// Fractional light fall-off at the image corners (cos^4-like, 0 = none).
    pub vignetting: f64,
    /// Linear illumination change across the image, fraction per half-width in x and y.
    pub gradient: [f64; 2],
    /// Gaussian defocus blur, sigma in pixels (0 = sharp).
    pub defocus_sigma_px: f64,
    /// Read noise, standard deviation in 8-bit levels.
    pub read_noise: f64,
    /// Shot noise: variance in levels^2 per level of signal.
    pub shot_noise_gain: f64,
    /// JPEG encode and decode at this quality, last of all; None for no JPEG loss.
    pub jpeg_quality: Option<u8>,
    /// Encode as `bayer_rggb8` and decode back: the demosaicing loss of a Bayer sensor.
    pub bayer_round_trip: bool,
}

impl SensorEffects {
    /// A sharp, noise-free sensor: the "easy" case.
    pub fn clean() -> Self {
        Self {
            exposure_s: 0.0,
            subframes: 1,
            gain: 1.0,
            vignetting: 0.0,
            gradient: [0.0, 0.0],
            defocus_sigma_px: 0.0,
            read_noise: 0.0,
            shot_noise_gain: 0.0,
            jpeg_quality: None,
            bayer_round_trip: false,
        }
    }

    /// A typical industrial camera under hall lighting.
    pub fn realistic() -> Self {
        Self {
            exposure_s: 0.008,
            subframes: 6,
            gain: 1.0,
            vignetting: 0.25,
            gradient: [0.08, -0.05],
            defocus_sigma_px: 0.6,
            read_noise: 1.5,
            shot_noise_gain: 0.08,
            jpeg_quality: None,
            bayer_round_trip: false,
        }
    }

    /// Applies everything after rendering; `seed` makes the noise reproducible.
    pub fn apply(
        &self,
        width: u32,
        height: u32,
        rgb: &mut [f32],
        seed: u64,
    ) -> Result<Image8, SynthError> {
        let (w, h) = (width as usize, height as usize);
        let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
        let r_max2 = cx * cx + cy * cy;
        if self.vignetting != 0.0 || self.gradient != [0.0, 0.0] || self.gain != 1.0 {
            for y in 0..h {
                let dy = (y as f64 - cy) / cy.max(1.0);
                for x in 0..w {
                    let dx = (x as f64 - cx) / cx.max(1.0);
                    let r2 = ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)) / r_max2;
                    let factor = self.gain
                        * (1.0 - self.vignetting * r2 * (2.0 - r2))
                        * (1.0 + self.gradient[0] * dx + self.gradient[1] * dy);
                    for c in &mut rgb[(y * w + x) * 3..(y * w + x) * 3 + 3] {
                        *c *= factor as f32;
                    }
                }
            }
        }
        if self.defocus_sigma_px > 0.0 {
            gaussian_blur(rgb, w, h, self.defocus_sigma_px);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let unit = Normal::new(0.0f64, 1.0).map_err(|e| SynthError::Scene {
            scene: "effects".into(),
            message: e.to_string(),
        })?;
        let noisy = self.read_noise > 0.0 || self.shot_noise_gain > 0.0;
        let mut bgr = vec![0u8; w * h * 3];
        for (px, out) in rgb.chunks_exact(3).zip(bgr.chunks_exact_mut(3)) {
            for (c, o) in [2usize, 1, 0].into_iter().zip(out.iter_mut()) {
                let mut level = 255.0 * px[c] as f64;
                if noisy {
                    let var =
                        self.read_noise * self.read_noise + self.shot_noise_gain * level.max(0.0);
                    level += var.sqrt() * unit.sample(&mut rng);
                }
                *o = level.round().clamp(0.0, 255.0) as u8;
            }
        }
        let mut image = Image8::from_vec(width, height, 3, bgr)?;
        if self.bayer_round_trip {
            let msg = skytrack_image::encode_image(&image, "bayer_rggb8")?;
            image = skytrack_image::decode_image(&msg, "synth bayer round trip", Target::Bgr)?;
        }
        if let Some(quality) = self.jpeg_quality {
            let msg =
                skytrack_image::encode_compressed(&image, CompressedFormat::Jpeg { quality })?;
            image = skytrack_image::decode_compressed(&msg, "synth jpeg round trip", Target::Bgr)?;
        }
        Ok(image)
    }
}

/// Separable Gaussian blur with clamped borders.
fn gaussian_blur(rgb: &mut [f32], w: usize, h: usize, sigma: f64) {
    let radius = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f32> = (-radius..=radius)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32)
        .collect();
    let sum: f32 = kernel.iter().sum();
    let kernel: Vec<f32> = kernel.iter().map(|k| k / sum).collect();
    let mut tmp = vec![0f32; rgb.len()];
    for y in 0..h {
        for x in 0..w {
            let mut acc = [0f32; 3];
            for (k, &kv) in kernel.iter().enumerate() {
                let sx = (x as isize + k as isize - radius).clamp(0, w as isize - 1) as usize;
                let p = &rgb[(y * w + sx) * 3..(y * w + sx) * 3 + 3];
                acc[0] += kv * p[0];
                acc[1] += kv * p[1];
                acc[2] += kv * p[2];
            }
            tmp[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&acc);
        }
    }
    for y in 0..h {
        for x in 0..w {
            let mut acc = [0f32; 3];
            for (k, &kv) in kernel.iter().enumerate() {
                let sy = (y as isize + k as isize - radius).clamp(0, h as isize - 1) as usize;
                let p = &tmp[(sy * w + x) * 3..(sy * w + x) * 3 + 3];
                acc[0] += kv * p[0];
                acc[1] += kv * p[1];
                acc[2] += kv * p[2];
            }
            rgb[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&acc);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blur_preserves_mean_and_clean_is_identity() {
        let (w, h) = (16, 12);
        let mut rgb: Vec<f32> = (0..w * h * 3)
            .map(|i| ((i * 37) % 100) as f32 / 100.0)
            .collect();
        let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
        let before = mean(&rgb);
        gaussian_blur(&mut rgb, w, h, 1.0);
        assert!((mean(&rgb) - before).abs() < 0.02);
        let mut flat = vec![0.5f32; w * h * 3];
        let img = SensorEffects::clean()
            .apply(w as u32, h as u32, &mut flat, 1)
            .unwrap();
        assert!(img.data().iter().all(|&v| v == 128));
    }

    #[test]
    fn noise_is_deterministic_for_a_seed() {
        let fx = SensorEffects::realistic();
        let run = |seed| {
            let mut rgb = vec![0.4f32; 8 * 8 * 3];
            fx.apply(8, 8, &mut rgb, seed).unwrap().data().to_vec()
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }
}
