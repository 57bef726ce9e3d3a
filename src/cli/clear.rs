//! `mavplan clear --link ADDR`: remove the vehicle's mission, geofence and rally
//! points (MISSION_CLEAR_ALL for each list; ArduPilot has no MAV_MISSION_TYPE_ALL).

use clap::Args;

use super::link_args::{self, LinkArgs, ListChoice};
use crate::error::CliResult;
use crate::link::MissionList;

#[derive(Debug, Args)]
pub struct ClearArgs {
    #[command(flatten)]
    pub link: LinkArgs,
    /// Clear only this list (by default all three).
    #[arg(long, value_enum)]
    pub only: Option<ListChoice>,
}

pub fn run(a: ClearArgs) -> CliResult {
    let opts = a.link.options()?;
    let lists: Vec<MissionList> = match a.only {
        Some(l) => vec![l.into()],
        None => MissionList::ALL.to_vec(),
    };
    let rt = link_args::runtime()?;
    rt.block_on(async {
        let mut link = link_args::connect(&opts, false).await?;
        let mut cleared = Vec::new();
        for &list in &lists {
            match link.clear_list(list).await {
                Ok(()) => cleared.push(list.name()),
                Err(e) if a.only.is_none() && link_args::unsupported_list(&e) => {
                    errln!("note: the vehicle has no {list} list; nothing to clear there");
                }
                Err(e) => return Err(link_args::link_failure(e)),
            }
        }
        link_args::note_other_vehicles(&link);
        let what = match cleared.as_slice() {
            ["mission"] => "the mission".to_string(),
            [one] => format!("the {one} list"),
            more => format!("the {} lists", more.join(", ")),
        };
        outln!("cleared {what} on system {}", link.vehicle().peer.system)?;
        Ok(())
    })
}
