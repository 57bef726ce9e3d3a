//! `mavplan download --link ADDR --out FILE`: read the vehicle's mission, geofence and
//! rally points into a file.

use std::path::PathBuf;

use clap::Args;
use serde_json::json;

use super::link_args::{self, LinkArgs, ListChoice};
use crate::error::{CliResult, Exit};
use crate::link::MissionList;
use crate::link::driver::fill_list;
use crate::mission::Mission;

#[derive(Debug, Args)]
pub struct DownloadArgs {
    #[command(flatten)]
    pub link: LinkArgs,
    /// Where to write the mission (.plan, .waypoints, .geojson, .kml).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Read only this list. By default all three are read (a vehicle without fence or
    /// rally support is noted and its mission still written).
    #[arg(long, value_enum)]
    pub only: Option<ListChoice>,
    /// No progress display and no vehicle line on stderr.
    #[arg(long, short)]
    pub quiet: bool,
    /// Print each list's item count, time, retries and measured round trip as JSON.
    #[arg(long)]
    pub json: bool,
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
    let lists: Vec<MissionList> = match a.only {
        Some(l) => vec![l.into()],
        None => MissionList::ALL.to_vec(),
    };
    let rt = link_args::runtime()?;
    let (mission, stats) = rt.block_on(async {
        let mut link = link_args::connect(&opts, a.quiet || a.json).await?;
        let v = link.vehicle();
        let mut mission = Mission::new(v.firmware, v.vehicle_type);
        let mut stats = Vec::new();
        let pb = link_args::progress_bar("download", a.quiet || a.json);
        let mut result = Ok(());
        for &list in &lists {
            match link
                .download_list(list, &mut link_args::on_progress(&pb, "download"))
                .await
            {
                Ok((items, s)) => {
                    stats.push((list, items.len(), s));
                    if let Err(e) = fill_list(&mut mission, list, &items) {
                        result = Err(link_args::link_failure(e));
                        break;
                    }
                }
                Err(e) if a.only.is_none() && link_args::unsupported_list(&e) => {
                    errln!("note: the vehicle has no {list} list ({e}); not read");
                }
                Err(e) => {
                    result = Err(link_args::link_failure(e));
                    break;
                }
            }
        }
        if let Some(pb) = &pb {
            pb.finish_and_clear();
        }
        link_args::note_other_vehicles(&link);
        result.map(|()| (mission, stats))
    })?;
    crate::formats::write_mission(&a.out, &mission).map_err(super::write_failure)?;
    if a.json {
        let j = json!({
            "result": "downloaded",
            "link": opts.address.to_string(),
            "file": a.out.display().to_string(),
            "firmware": mission.firmware,
            "items": mission.items.len(),
            "home": mission.home.is_some(),
            "lists": stats.iter().map(|(list, n, s)| json!({
                "list": list,
                "items": n,
                "download": link_args::stats_json(s),
            })).collect::<Vec<_>>(),
        });
        outln!("{}", serde_json::to_string_pretty(&j).unwrap_or_default())?;
        return Ok(());
    }
    let mut extra = String::new();
    if !mission.fence.is_empty() {
        let n = mission.fence.to_items().len();
        extra.push_str(&format!(", {n} fence items"));
    }
    if !mission.rally.is_empty() {
        extra.push_str(&format!(", {} rally points", mission.rally.len()));
    }
    outln!(
        "downloaded {} items{}{extra} to {}",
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
