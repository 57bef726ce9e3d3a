//! The seven files of a planned mission, written as a set: every text is rendered
//! first, then each goes into a temporary file beside its target, and only when all
//! of them are on disk are they renamed into place. A failure before the renames
//! leaves the old set (or nothing) and no temporary files.

use std::io::Write;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::PlannedMission;
use crate::formats::{self, Format};

/// Where the files went.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionFiles {
    pub plan: PathBuf,
    pub waypoints: PathBuf,
    pub geojson: PathBuf,
    pub kml: PathBuf,
    pub route_json: PathBuf,
    /// The geofence for Mission Planner (QGC WPL 110 with MAV_CMD 5001-5004).
    pub fence_waypoints: PathBuf,
    /// The rally points for Mission Planner (QGC WPL 110 with MAV_CMD 5100).
    pub rally_waypoints: PathBuf,
}

impl MissionFiles {
    pub fn all(&self) -> [&Path; 7] {
        [
            &self.plan,
            &self.waypoints,
            &self.geojson,
            &self.kml,
            &self.route_json,
            &self.fence_waypoints,
            &self.rally_waypoints,
        ]
    }
}

#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error("mission name '{0}' cannot be a file name")]
    BadName(String),
    #[error("cannot render {what}: {message}")]
    Render { what: &'static str, message: String },
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

impl WriteError {
    /// A bad name is the request's fault; a failed render or write is an output failure.
    pub fn kind(&self) -> super::ErrorKind {
        match self {
            WriteError::BadName(_) => super::ErrorKind::BadInput,
            WriteError::Render { .. } | WriteError::Io { .. } => super::ErrorKind::Output,
        }
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> WriteError + '_ {
    move |source| WriteError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Write NAME.plan, NAME.waypoints, NAME.geojson, NAME.kml, NAME.route.json,
/// NAME.fence.waypoints and NAME.rally.waypoints into `out_dir` (created if missing),
/// all or none.
pub fn write_mission_files(
    planned: &PlannedMission,
    out_dir: &Path,
    name: &str,
) -> Result<MissionFiles, WriteError> {
    if name.is_empty() || name.contains(['/', '\\']) || name == "." || name == ".." {
        return Err(WriteError::BadName(name.to_string()));
    }
    let m = &planned.mission;
    // The GeoJSON and KML draw the flight as flown (take-off, helices, turns, the
    // approach or the way home), not the planner's curve, which starts at the
    // route's altitude over the start.
    let route_amsl = &planned.flown_path_amsl;
    let render = |what: &'static str, r: Result<String, formats::ContentError>| {
        r.map_err(|e| WriteError::Render {
            what,
            message: e.to_string(),
        })
    };
    let texts = [
        ("plan", render(".plan", Format::QgcPlan.render(m))?),
        (
            "waypoints",
            render(".waypoints", Format::Waypoints.render(m))?,
        ),
        (
            "geojson",
            render(
                ".geojson",
                formats::geojson::write_geojson(m, Some(route_amsl)),
            )?,
        ),
        (
            "kml",
            render(".kml", formats::kml::write_kml(m, Some(route_amsl)))?,
        ),
        ("route.json", planned.route.to_json()),
        (
            "fence.waypoints",
            render(
                ".fence.waypoints",
                formats::waypoints::write_fence_waypoints(m),
            )?,
        ),
        (
            "rally.waypoints",
            render(
                ".rally.waypoints",
                formats::waypoints::write_rally_waypoints(m),
            )?,
        ),
    ];
    std::fs::create_dir_all(out_dir).map_err(io(out_dir))?;
    let target = |ext: &str| out_dir.join(format!("{name}.{ext}"));
    // All temporaries first; dropping them on an error removes them.
    let mut staged = Vec::with_capacity(texts.len());
    for (ext, text) in &texts {
        let path = target(ext);
        let mut tmp = tempfile::Builder::new()
            .prefix(".mavplan-")
            .suffix(".tmp")
            .tempfile_in(out_dir)
            .map_err(io(&path))?;
        tmp.write_all(text.as_bytes()).map_err(io(&path))?;
        // Temporary files are created private (0600); the results are ordinary files.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            tmp.as_file()
                .set_permissions(std::fs::Permissions::from_mode(0o644))
                .map_err(io(&path))?;
        }
        staged.push((tmp, path));
    }
    // On the disk before any is renamed; all at once, so that a journaling file system
    // commits them together instead of once per file (ext4 here: the first of seven
    // took 12 ms under load, the other six about 1 ms each).
    staged
        .par_iter()
        .try_for_each(|(tmp, path)| tmp.as_file().sync_all().map_err(io(path)))?;
    for (tmp, path) in staged {
        tmp.persist(&path).map_err(|e| WriteError::Io {
            path: path.display().to_string(),
            source: e.error,
        })?;
    }
    Ok(MissionFiles {
        plan: target("plan"),
        waypoints: target("waypoints"),
        geojson: target("geojson"),
        kml: target("kml"),
        route_json: target("route.json"),
        fence_waypoints: target("fence.waypoints"),
        rally_waypoints: target("rally.waypoints"),
    })
}
