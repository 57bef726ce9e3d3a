//! Terrain: DEMs through GDAL, the local metric frame, and elevation queries.

pub mod dem;
pub mod frame;
pub mod grid;
pub mod ground;

pub use dem::{BoundsWgs84, Dem, DemInfo};
pub use frame::LocalFrame;
pub use grid::{ElevationGrid, NoHeight, Raster};
pub use ground::{Ground, MemoGround, SourceGround};

/// Why a DEM could not be used.
#[derive(Debug, thiserror::Error)]
pub enum TerrainError {
    #[error("cannot open DEM {path}: {reason}")]
    Open { path: String, reason: String },
    #[error("DEM {path} refused: {reason}")]
    Refused { path: String, reason: String },
    #[error("GDAL failed ({what}): {source}")]
    Gdal {
        what: &'static str,
        #[source]
        source: gdal::errors::GdalError,
    },
    #[error("warping the DEM failed: {0}")]
    Warp(String),
}

impl TerrainError {
    pub(crate) fn gdal(what: &'static str) -> impl FnOnce(gdal::errors::GdalError) -> TerrainError {
        move |source| TerrainError::Gdal { what, source }
    }
}
