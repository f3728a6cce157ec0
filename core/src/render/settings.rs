//! Image-wide render settings, and the specialisations a benchmark can turn
//! off.

use super::mode::TraceMode;
use crate::geometry::TriangleTestKind;

/// Image-wide render settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderSettings {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Reflection bounces after the primary hit (0: none).
    pub max_depth: u32,
    /// Tile edge length in pixels for [`render_image`].
    pub tile_size: u32,
    /// How rays are traced (does not change the pixels).
    pub mode: TraceMode,
    /// The ray/triangle test (changes the pixels, a little: each test gives
    /// the same pixels in every mode).
    pub triangle_test: TriangleTestKind,
    /// Shading work to do even where the scene does not need it (to measure
    /// what each specialisation saves; the pixels do not change).
    pub force: ForceWork,
}

/// Specialisations to turn off, each forcing the general code path.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ForceWork {
    /// Run the light loop even without lights.
    pub lights: bool,
    /// Interpolate texcoords and fetch texels even without textured materials.
    pub textures: bool,
    /// Look up reflectivity and follow bounces even without mirrors.
    pub reflections: bool,
    /// Interpolate vertex normals even where the scene has none.
    pub vertex_normals: bool,
    /// Trace tiles whose rays all miss the scene instead of filling them with the background.
    pub empty_tiles: bool,
}

impl ForceWork {
    /// Everything forced: the build that always does the work.
    pub const ALL: ForceWork =
        ForceWork { lights: true, textures: true, reflections: true, vertex_normals: true, empty_tiles: true };
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 512,
            height: 512,
            max_depth: 3,
            tile_size: 32,
            mode: TraceMode::Auto,
            triangle_test: TriangleTestKind::Watertight,
            force: ForceWork::default(),
        }
    }
}
