//! `game strip`: the paper's figure 8 for one scene and view. The photon-map reference,
//! the image without caustics, and the baked caustics with the shell and the grid
//! layout in each interpolation mode (nearest, blend, aligned), side by side in one PNG,
//! with an error heat map under each panel and the error numbers printed as a table.

use std::path::Path;

use anyhow::{Context, Result};
use engine::caustics::{BakedEmitter, LightInterpolation, OutsidePolicy, attach_emitters};
use engine::import::SceneDescription;
use engine::prelude::*;
use engine::render::PhotonMapSettings;
use engine::render::film::to_srgb8;
use glam::Vec3;

use crate::cli::{StripArgs, ViewArgs};
use crate::metrics::{CausticRegion, metrics};
use crate::overrides::{set_camera, set_light, set_light_size};

/// Gap between panels, pixels.
const GAP: u32 = 4;
/// Colour of the gaps.
const GAP_COLOUR: [u8; 3] = [24, 24, 28];

/// One panel: where its caustics come from.
pub enum Source<'a> {
    /// The photon-map reference.
    PhotonMap,
    /// No caustics.
    Off,
    /// These volumes, read in this mode.
    Baked(&'a [BakedEmitter], LightInterpolation),
}

/// Renders the scene's view once with `source` and returns the linear radiance.
pub fn render(args: &ViewArgs, description: &SceneDescription, source: &Source) -> Result<Vec<Vec3>> {
    let integrator = match source {
        Source::PhotonMap => IntegratorKind::PhotonMap(PhotonMapSettings {
            photons_per_light: args.photons,
            radius: args.photon_radius,
            max_bounces: 8,
        }),
        _ => IntegratorKind::Whitted,
    };
    let mut runtime = Runtime::new(RenderSettings {
        width: args.size,
        height: args.size,
        integrator,
        ..RenderSettings::default()
    });
    let spawned = runtime.spawn(description);
    if let Source::Baked(emitters, interpolation) = source {
        attach_emitters(
            &mut runtime.world,
            &spawned,
            emitters,
            *interpolation,
            OutsidePolicy::Fade { margin: 0.1 },
        );
    }
    set_light(&mut runtime.world, args.light_dir, None)?;
    set_light_size(&mut runtime.world, args.light_angle)?;
    let camera = crate::overrides::camera_object(description, 0)?;
    set_camera(
        &mut runtime.world,
        description.objects[camera].world,
        args.camera_pos,
        args.camera_target,
        None,
    )?;
    runtime.run_frame();
    Ok(runtime.framebuffer().pixels.clone())
}

/// A black-red-yellow-white ramp for `t` in [0, 1].
pub fn heat_colour(t: f32) -> [u8; 3] {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 1.0 };
    let channel = |start: f32| ((t - start) * 3.0).clamp(0.0, 1.0);
    [channel(0.0), channel(1.0 / 3.0), channel(2.0 / 3.0)].map(|c| (c * 255.0 + 0.5) as u8)
}

/// Copies `panel` (size x size) into `canvas` at panel column `column`, row `row`.
fn blit(canvas: &mut [u8], canvas_width: u32, size: u32, column: u32, row: u32, panel: &[[u8; 3]]) {
    let (x0, y0) = (GAP + column * (size + GAP), GAP + row * (size + GAP));
    for y in 0..size {
        for x in 0..size {
            let at = (((y0 + y) * canvas_width + x0 + x) * 3) as usize;
            canvas[at..at + 3].copy_from_slice(&panel[(y * size + x) as usize]);
        }
    }
}

pub fn write_rgb8(path: &Path, width: u32, height: u32, bytes: &[u8]) -> Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(bytes)?;
    writer.finish()?;
    Ok(())
}

/// Runs `game strip`.
pub fn strip(args: &StripArgs) -> Result<()> {
    anyhow::ensure!(
        args.view.photon_radius.is_finite() && args.view.photon_radius > 0.0,
        "--photon-radius must be > 0, got {}",
        args.view.photon_radius
    );
    anyhow::ensure!(
        args.view.exposure.is_finite() && args.view.exposure > 0.0,
        "--exposure must be > 0, got {}",
        args.view.exposure
    );
    let description = engine::import::import_gltf(&args.scene)?;
    let (shells, grid) = crate::bake::shells_and_grid(&args.scene, args.grid_resolution)?;
    let layouts = [("shells", shells), ("grid", grid)];
    let mut baked = Vec::new();
    for (name, settings) in &layouts {
        tracing::info!("{name} layout: {:?}", settings.layout);
        baked.push((
            *name,
            crate::bake::bake_with_progress(&description, &args.scene, settings, false)?,
        ));
    }
    let modes = [
        ("nearest", LightInterpolation::Nearest),
        ("blend", LightInterpolation::Blend),
        ("aligned", LightInterpolation::Aligned),
    ];
    let reference = render(&args.view, &description, &Source::PhotonMap)?;
    let off = render(&args.view, &description, &Source::Off)?;
    let mut panels: Vec<(String, Vec<Vec3>)> = vec![("caustics off".into(), off.clone())];
    for (layout, emitters) in &baked {
        for (mode, interpolation) in modes {
            let image = render(&args.view, &description, &Source::Baked(emitters, interpolation))?;
            panels.push((format!("{layout} {mode}"), image));
        }
    }

    // The caustic region: where the reference exceeds the caustics-off image.
    let caustic_of = |i: usize| (reference[i] - off[i]).element_sum() / 3.0;
    let caustic_region = CausticRegion::new(&reference, &off, args.view.threshold);
    let mut region = vec![false; reference.len()];
    for &i in &caustic_region.pixels {
        region[i] = true;
    }
    let region_pixels = caustic_region.pixels.len();
    anyhow::ensure!(
        region_pixels > 0,
        "no pixel of the reference has caustic light above --threshold {}: nothing to compare",
        args.view.threshold
    );
    let heat_scale = (caustic_region.caustic_sum / region_pixels as f64) as f32;

    let size = args.view.size;
    let columns = 1 + panels.len() as u32;
    let (width, height) = (GAP + columns * (size + GAP), GAP + 2 * (size + GAP));
    let mut canvas: Vec<u8> = GAP_COLOUR
        .iter()
        .copied()
        .cycle()
        .take((width * height * 3) as usize)
        .collect();
    let tone = |image: &[Vec3]| -> Vec<[u8; 3]> { image.iter().map(|&p| to_srgb8(p, args.view.exposure)).collect() };
    blit(&mut canvas, width, size, 0, 0, &tone(&reference));
    let caustic_heat: Vec<[u8; 3]> = (0..reference.len())
        .map(|i| heat_colour(caustic_of(i) / (4.0 * heat_scale)))
        .collect();
    blit(&mut canvas, width, size, 0, 1, &caustic_heat);

    println!(
        "{} at {size}x{size}: reference = photon map, {} photons per light, radius {} m; caustic region: \
         {region_pixels} pixels where the reference exceeds the caustics-off image by {}",
        args.scene.display(),
        args.view.photons,
        args.view.photon_radius,
        args.view.threshold
    );
    println!(
        "| panel | relative L1 of the caustic (region) | relative MAE of the radiance (region) | \
         PSNR (region, dB) | relative MAE (whole image) | caustic energy / reference |"
    );
    println!("|---|---|---|---|---|---|");
    for (column, (label, image)) in panels.iter().enumerate() {
        let in_region = metrics(image, &reference, |i| region[i]);
        let whole = metrics(image, &reference, |_| true);
        let caustic_l1 = caustic_region.relative_l1(image, &reference);
        let energy = caustic_region.energy(image, &off);
        println!(
            "| {label} | {caustic_l1:.3} | {:.3} | {:.2} | {:.3} | {energy:.3} |",
            in_region.relative_mae, in_region.psnr, whole.relative_mae
        );
        let column = column as u32 + 1;
        blit(&mut canvas, width, size, column, 0, &tone(image));
        let heat: Vec<[u8; 3]> = image
            .iter()
            .zip(&reference)
            .map(|(a, b)| heat_colour((*a - *b).abs().element_sum() / 3.0 / heat_scale))
            .collect();
        blit(&mut canvas, width, size, column, 1, &heat);
    }
    write_rgb8(&args.out, width, height, &canvas)?;
    println!(
        "wrote {}: top row reference, {}; bottom row the reference's caustic (scale 4x the region's mean) \
         and each panel's |error| (black 0, white >= the region's mean caustic {heat_scale:.4} W/m^2/sr)",
        args.out.display(),
        panels.iter().map(|(l, _)| l.as_str()).collect::<Vec<_>>().join(", ")
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::heat_colour;

    #[test]
    fn heat_ramp_runs_black_to_white() {
        assert_eq!(heat_colour(0.0), [0, 0, 0]);
        assert_eq!(heat_colour(1.0), [255, 255, 255]);
        assert_eq!(heat_colour(f32::NAN), [255, 255, 255]);
        assert_eq!(heat_colour(1.0 / 3.0), [255, 0, 0]);
    }
}
