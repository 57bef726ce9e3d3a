//! `mavplan download --link ADDR --out FILE`: read the vehicle's mission into a file.

use std::path::PathBuf;

use clap::Args;

use super::link_args::{self, LinkArgs};
use crate::error::{CliResult, Exit};

#[derive(Debug, Args)]
pub struct DownloadArgs {
    #[command(flatten)]
    pub link: LinkArgs,
    /// Where to write the mission (.plan, .waypoints, .geojson, .kml).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

pub fn run(a: DownloadArgs) -> CliResult {
    let opts = a.link.options()?;
    if crate::formats::Format::from_path(&a.out).is_none() {
        return Err(crate::error::Failure::msg(
            Exit::Usage,
            format!(
                "{}: unsupported mission file extension (use .plan, .waypoints, .geojson or .kml)",
                a.out.display()
            ),
        ));
    }
    let rt = link_args::runtime()?;
    let mission = rt.block_on(async {
        let mut link = link_args::connect(&opts, false).await?;
        let pb = link_args::progress_bar("download");
        let m = link
            .download(&mut link_args::on_progress(&pb))
            .await
            .map_err(link_args::link_failure);
        link_args::note_other_vehicles(&link);
        if let Some(pb) = &pb {
            pb.finish_and_clear();
        }
        m
    })?;
    crate::formats::write_mission(&a.out, &mission).map_err(super::write_failure)?;
    outln!(
        "downloaded {} items{} to {}",
        mission.items.len(),
        if mission.home.is_some() {
            " and home"
        } else {
            ""
        },
        a.out.display()
    )?;
    Ok(())
}
