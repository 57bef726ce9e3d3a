//! `mavplan upload FILE --link ADDR`: upload a mission file, read it back, verify.

use std::path::PathBuf;

use clap::Args;
use serde_json::json;

use super::link_args::{self, LinkArgs};
use crate::error::{CliResult, Exit, Failure, OrExit};
use crate::link::LinkError;
use crate::link::driver::state_after_failed_upload;

#[derive(Debug, Args)]
pub struct UploadArgs {
    /// Mission file (.plan, .waypoints, .geojson, .kml).
    pub file: PathBuf,
    #[command(flatten)]
    pub link: LinkArgs,
    /// Print the verification report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Upload a mission with no items (it empties the vehicle's mission, as
    /// `mavplan clear` does); refused without this.
    #[arg(long)]
    pub allow_empty: bool,
}

pub fn run(a: UploadArgs) -> CliResult {
    let opts = a.link.options()?;
    let mission = crate::formats::read_mission(&a.file).or_exit(Exit::BadInput)?;
    if mission.items.is_empty() && !a.allow_empty {
        return Err(Failure::msg(
            Exit::BadInput,
            format!(
                "{} has no mission items: uploading it would empty the vehicle's mission \
                 (use `mavplan clear`, or --allow-empty if that is what you mean)",
                a.file.display()
            ),
        ));
    }
    let rt = link_args::runtime()?;
    rt.block_on(async {
        let mut link = link_args::connect(&opts, a.json).await?;
        let v = link.vehicle();
        if mission.firmware != v.firmware {
            errln!(
                "note: {} is planned for {:?} but the vehicle runs {:?}; numbering items for {:?}",
                a.file.display(),
                mission.firmware,
                v.firmware,
                v.firmware
            );
        }
        // `Link::upload` numbers the items for the vehicle (DO_JUMP targets move with
        // ArduPilot's home at seq 0).
        let pb = link_args::progress_bar("upload");
        let result = link
            .upload(&mission, &mut link_args::on_progress(&pb))
            .await;
        if let Some(pb) = &pb {
            pb.finish_and_clear();
        }
        let report = match result {
            Ok(r) => r,
            Err(LinkError::Protocol(e)) => {
                if a.json {
                    let j = json!({
                        "result": "failed",
                        "link": opts.address.to_string(),
                        "firmware": v.firmware,
                        "system": v.peer.system,
                        "error": e.to_string(),
                        "vehicle_state": state_after_failed_upload(v.firmware),
                    });
                    outln!("{}", serde_json::to_string_pretty(&j).unwrap_or_default())?;
                }
                return Err(Failure::msg(
                    Exit::Link,
                    format!(
                        "upload to {} failed: {e}\n{}",
                        opts.address,
                        state_after_failed_upload(v.firmware)
                    ),
                ));
            }
            Err(e) => return Err(link_args::link_failure(e)),
        };
        link_args::note_other_vehicles(&link);
        let verified = report.verify.verified();
        if a.json {
            let j = json!({
                "result": if verified { "verified" } else { "differs" },
                "link": opts.address.to_string(),
                "firmware": v.firmware,
                "system": v.peer.system,
                "component": v.peer.component,
                "items_sent": report.sent.len(),
                "items_read_back": report.read_back.len(),
                "differences": report.verify.differences,
                "normalized": report.verify.normalized,
            });
            outln!("{}", serde_json::to_string_pretty(&j).unwrap_or_default())?;
        } else {
            for n in &report.verify.normalized {
                outln!(
                    "normalized: item {} {}: {} -> {} ({})",
                    n.seq,
                    n.field,
                    n.sent,
                    n.read_back,
                    n.why
                )?;
            }
            if verified {
                let home = if v.firmware.home_is_item_zero() {
                    " plus home at seq 0"
                } else {
                    ""
                };
                outln!(
                    "verified: {} items{home} on system {} ({:?}) read back as sent",
                    mission.items.len(),
                    v.peer.system,
                    v.firmware
                )?;
            }
        }
        if !verified {
            return Err(Failure::msg(
                Exit::Link,
                format!(
                    "the vehicle's read-back differs from the upload:\n{}\n\
                     The upload completed, so the vehicle now holds the mission as read back: \
                     upload again or clear it before flying",
                    report.verify.describe()
                ),
            ));
        }
        Ok(())
    })
}
