//! `mavplan clear --link ADDR`: remove the vehicle's mission (MISSION_CLEAR_ALL).

use clap::Args;

use super::link_args::{self, LinkArgs};
use crate::error::CliResult;

#[derive(Debug, Args)]
pub struct ClearArgs {
    #[command(flatten)]
    pub link: LinkArgs,
}

pub fn run(a: ClearArgs) -> CliResult {
    let opts = a.link.options()?;
    let rt = link_args::runtime()?;
    rt.block_on(async {
        let mut link = link_args::connect(&opts, false).await?;
        link.clear().await.map_err(link_args::link_failure)?;
        link_args::note_other_vehicles(&link);
        outln!(
            "cleared the mission on system {}",
            link.vehicle().peer.system
        )?;
        Ok(())
    })
}
