//! The caustic representation the demo reads, switchable at run time: the
//! volume as baked, or one made from it in memory: the 8-bit table, multi-resolution
//! bricks or interpolating wavelets (grid volumes), spherical harmonics (volumes of geodesic light samples),
//! principal components (volumes of more light samples than components) or spherical
//! harmonics per shell (shell volumes).
//! A representation a volume cannot take leaves it as baked, and says why.

use std::sync::Arc;

use engine::caustics::{CausticVolume, ValueEncoding};

/// What the emitters read.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Representation {
    /// The volume as baked (its sidecar's choice).
    #[default]
    AsBaked,
    /// Square-root 8-bit codes against each light sample's peak.
    EightBit,
    /// 8-bit multi-resolution bricks at this tolerance (grid volumes only).
    Bricks(f32),
    /// Interpolating wavelets at this tolerance of the light's square root (grid
    /// volumes only).
    Wavelets(f32),
    /// Spherical harmonics of this order over the light samples (geodesic sets only).
    Harmonics(u32),
    /// The mean and this many principal components of the light samples.
    Components(u32),
    /// Spherical harmonics of this order per shell per light sample (shell volumes).
    ShellHarmonics(u32),
}

impl Representation {
    /// Every choice the panel offers.
    pub const CHOICES: [Representation; 7] = [
        Representation::AsBaked,
        Representation::EightBit,
        Representation::Bricks(0.001),
        Representation::Wavelets(0.01),
        Representation::Harmonics(5),
        Representation::Components(16),
        Representation::ShellHarmonics(11),
    ];

    /// A short name.
    pub fn name(self) -> String {
        match self {
            Representation::AsBaked => "as baked".into(),
            Representation::EightBit => "8-bit".into(),
            Representation::Bricks(tolerance) => format!("bricks {tolerance}"),
            Representation::Wavelets(tolerance) => format!("wavelets {tolerance}"),
            Representation::Harmonics(order) => format!("SH {order}"),
            Representation::Components(count) => format!("PCA {count}"),
            Representation::ShellHarmonics(order) => format!("shell SH {order}"),
        }
    }

    /// `baked` in this representation, or why it cannot take it.
    pub fn apply(self, baked: &Arc<CausticVolume>) -> Result<Arc<CausticVolume>, String> {
        let converted = match self {
            Representation::AsBaked => return Ok(baked.clone()),
            Representation::EightBit
                if baked.is_directional()
                    || baked.harmonics_order().is_some()
                    || baked.components().is_some()
                    || baked.shell_harmonics_order().is_some() =>
            {
                return Err("8-bit tables hold no signed values".into());
            }
            Representation::EightBit if baked.is_multiresolution() => {
                return Err("already multi-resolution".into());
            }
            Representation::EightBit => CausticVolume::decode(&baked.encode(ValueEncoding::U8)),
            Representation::Bricks(tolerance) => baked.to_multiresolution(tolerance, ValueEncoding::U8),
            Representation::Wavelets(tolerance) => baked.to_wavelets(tolerance),
            Representation::Harmonics(order) => baked.to_harmonics(order),
            Representation::Components(count) => baked.to_components(count),
            Representation::ShellHarmonics(order) => baked.to_shell_harmonics(order),
        };
        converted.map(Arc::new).map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use engine::caustics::{DepositQuantity, LayoutDescription, LightSampleSet, SamplePlacement, VolumeHeader};

    #[test]
    fn each_representation_converts_what_it_can_and_says_why_not() {
        let header = VolumeHeader {
            centre: [0.0; 3],
            bounding_radius: 1.0,
            layout: LayoutDescription::Grid {
                resolution: 8,
                half_extent: 3.0,
            },
            light_samples: LightSampleSet::Geodesic {
                level: 2,
                placement: SamplePlacement::Vertices,
            },
            quantity: DepositQuantity::FacingCentre,
            photons_per_sample: 1000,
            max_bounces: 4,
            harmonics: None,
            components: None,
            shell_harmonics: None,
        };
        let values = (0..162 * 512).map(|i| [(i % 97) as f32 * 0.01; 3]).collect();
        let baked = Arc::new(CausticVolume::new(header, values).expect("consistent"));
        let eight_bit = Representation::EightBit.apply(&baked).expect("a full table");
        assert!(eight_bit.memory_bytes() * 3 < baked.memory_bytes());
        let bricks = Representation::Bricks(0.001).apply(&baked).expect("a grid");
        assert!(bricks.is_multiresolution());
        let wavelets = Representation::Wavelets(0.01).apply(&baked).expect("a grid");
        assert!(wavelets.is_wavelets() && wavelets.memory_bytes() < baked.memory_bytes());
        let harmonics = Representation::Harmonics(5)
            .apply(&baked)
            .expect("162 geodesic samples");
        assert_eq!(harmonics.table_count(), 36);
        let components = Representation::Components(16).apply(&baked).expect("162 samples");
        assert_eq!(components.table_count(), 17);
        assert!(Arc::ptr_eq(
            &Representation::AsBaked.apply(&baked).expect("itself"),
            &baked
        ));
        let error = Representation::EightBit.apply(&harmonics).expect_err("signed");
        assert!(error.contains("signed"), "{error}");
        assert!(
            Representation::Harmonics(5).apply(&harmonics).is_err(),
            "harmonics of harmonics"
        );
        let error = Representation::Wavelets(0.01).apply(&harmonics).expect_err("harmonics");
        assert!(error.contains("full table"), "{error}");
        let error = Representation::ShellHarmonics(11).apply(&baked).expect_err("a grid");
        assert!(error.contains("shell layout"), "{error}");
        let shells = VolumeHeader {
            layout: LayoutDescription::Shells {
                radii: vec![1.0, 2.0],
                direction_level: 2,
            },
            light_samples: LightSampleSet::Sphere,
            ..baked.header().clone()
        };
        let shell_volume = Arc::new(CausticVolume::new(shells, vec![[0.5; 3]; 2 * 162]).expect("consistent"));
        let fitted = Representation::ShellHarmonics(11)
            .apply(&shell_volume)
            .expect("162 directions");
        assert_eq!(fitted.shell_harmonics_order(), Some(11));
        assert_eq!(fitted.bytes_per_sample(ValueEncoding::F32), 2 * 144 * 12);
        let error = Representation::EightBit.apply(&fitted).expect_err("signed");
        assert!(error.contains("signed"), "{error}");
    }
}
