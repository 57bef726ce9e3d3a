//! `mavplan upload FILE --link ADDR`: upload a mission file's mission, geofence and
//! rally points, read each back, verify.

use std::path::PathBuf;

use clap::Args;
use serde_json::json;

use super::link_args::{self, LinkArgs, ListChoice};
use crate::error::{CliResult, Exit, Failure, OrExit};
use crate::link::driver::state_after_failed_upload;
use crate::link::{ListReport, MissionList};
use crate::mission::{Firmware, Mission};

#[derive(Debug, Args)]
pub struct UploadArgs {
    /// Mission file (.plan, .waypoints, .geojson, .kml).
    pub file: PathBuf,
    #[command(flatten)]
    pub link: LinkArgs,
    /// Print the verification report, and each list's time, retries and measured
    /// round trip, as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Upload only this list. By default the mission goes, then the fence and the
    /// rally points when the file has them.
    #[arg(long, value_enum)]
    pub only: Option<ListChoice>,
    /// No progress display and no vehicle line on stderr.
    #[arg(long, short)]
    pub quiet: bool,
    /// Upload a list with no items (it empties that list on the vehicle, as
    /// `mavplan clear` does); refused without this.
    #[arg(long)]
    pub allow_empty: bool,
}

/// The lists an upload sends: `--only`'s, or the mission and whichever of fence and
/// rally the mission has.
fn lists_to_send(mission: &Mission, only: Option<ListChoice>) -> Vec<MissionList> {
    match only {
        Some(l) => vec![l.into()],
        None => {
            let mut v = vec![MissionList::Mission];
            if !mission.fence.is_empty() {
                v.push(MissionList::Fence);
            }
            if !mission.rally.is_empty() {
                v.push(MissionList::Rally);
            }
            v
        }
    }
}

fn is_empty(mission: &Mission, list: MissionList) -> bool {
    match list {
        MissionList::Mission => mission.items.is_empty(),
        MissionList::Fence => mission.fence.is_empty(),
        MissionList::Rally => mission.rally.is_empty(),
    }
}

/// What a failed upload of `list` leaves on the vehicle.
fn state_after_failure(firmware: Firmware, list: MissionList) -> &'static str {
    match (list, firmware) {
        (MissionList::Mission, f) => state_after_failed_upload(f),
        (MissionList::Fence, _) | (MissionList::Rally, Firmware::Px4) => {
            "the vehicle commits this list only when an upload completes: it is unchanged"
        }
        (MissionList::Rally, Firmware::ArduPilot) => {
            "ArduPilot writes rally points as they arrive: the stored list may now be partly \
             overwritten; upload again or clear it"
        }
    }
}

fn list_json(r: &ListReport) -> serde_json::Value {
    json!({
        "list": r.list,
        "verified": r.verify.verified(),
        "items_sent": r.sent.len(),
        "items_read_back": r.read_back.len(),
        "differences": r.verify.differences,
        "normalized": r.verify.normalized,
        "upload": link_args::stats_json(&r.upload),
        "read_back": link_args::stats_json(&r.download),
    })
}

pub fn run(a: UploadArgs) -> CliResult {
    let opts = a.link.options()?;
    let mission = crate::formats::read_mission(&a.file).or_exit(Exit::BadInput)?;
    let lists = lists_to_send(&mission, a.only);
    for &list in &lists {
        if is_empty(&mission, list) && !a.allow_empty {
            let what = match list {
                MissionList::Mission => "mission items",
                MissionList::Fence => "geofence",
                MissionList::Rally => "rally points",
            };
            return Err(Failure::msg(
                Exit::BadInput,
                format!(
                    "{} has no {what}: uploading it would empty the vehicle's {list} list \
                     (use `mavplan clear`, or --allow-empty if that is what you mean)",
                    a.file.display()
                ),
            ));
        }
    }
    let rt = link_args::runtime()?;
    rt.block_on(async {
        let mut link = link_args::connect(&opts, a.json || a.quiet).await?;
        let v = link.vehicle();
        if mission.firmware != v.firmware && lists.contains(&MissionList::Mission) {
            errln!(
                "note: {} is planned for {:?} but the vehicle runs {:?}; numbering items for {:?}",
                a.file.display(),
                mission.firmware,
                v.firmware,
                v.firmware
            );
        }
        if lists.contains(&MissionList::Fence)
            && let Some(alt) = mission.fence.max_alt_amsl_m
        {
            errln!(
                "note: the fence's altitude limit ({alt:.0} m AMSL) is a parameter, not a fence \
                 item: set FENCE_ALT_MAX (ArduPilot, metres above home) or GF_MAX_VER_DIST (PX4) \
                 yourself"
            );
        }
        // Each list is uploaded and read back before the next goes (`Link::upload_list`
        // numbers nothing itself: the mission's items come numbered for the vehicle,
        // DO_JUMP targets moved with ArduPilot's home at seq 0).
        let pb = link_args::progress_bar("upload", a.quiet || a.json);
        let mut reports: Vec<ListReport> = Vec::new();
        let mut failure = None;
        for &list in &lists {
            let items = crate::link::driver::list_items(&v, &mission, list);
            let r = link
                .upload_list(list, items, &mut link_args::on_progress(&pb, "upload"))
                .await;
            match r {
                Ok(r) => reports.push(r),
                Err(e) => {
                    failure = Some((list, e));
                    break;
                }
            }
        }
        if let Some(pb) = &pb {
            pb.finish_and_clear();
        }
        let lists_json: Vec<_> = reports.iter().map(list_json).collect();
        if let Some((list, e)) = failure {
            let Some(pe) = e.protocol() else {
                return Err(link_args::link_failure(e));
            };
            let state = state_after_failure(v.firmware, list);
            if a.json {
                let j = json!({
                    "result": "failed",
                    "link": opts.address.to_string(),
                    "firmware": v.firmware,
                    "system": v.peer.system,
                    "list": list,
                    "error": pe.to_string(),
                    "vehicle_state": state,
                    "lists": lists_json,
                });
                outln!("{}", serde_json::to_string_pretty(&j).unwrap_or_default())?;
            }
            let done: Vec<String> = reports.iter().map(|r| r.list.to_string()).collect();
            let before = if done.is_empty() {
                String::new()
            } else {
                format!(" (uploaded and verified before it: {})", done.join(", "))
            };
            return Err(Failure::msg(
                Exit::Link,
                format!(
                    "upload of the {list} list to {} failed: {e}{before}\n{state}",
                    opts.address
                ),
            ));
        }
        link_args::note_other_vehicles(&link);
        let verified = reports.iter().all(|r| r.verify.verified());
        if a.json {
            let mission_report = reports.iter().find(|r| r.list == MissionList::Mission);
            // Every list's differences and normalizations, each naming its list.
            let tagged = |pick: fn(&ListReport) -> serde_json::Value| -> Vec<serde_json::Value> {
                reports
                    .iter()
                    .flat_map(|r| {
                        let list = r.list;
                        pick(r)
                            .as_array()
                            .cloned()
                            .unwrap_or_default()
                            .into_iter()
                            .map(move |mut d| {
                                if let Some(o) = d.as_object_mut() {
                                    o.insert("list".into(), json!(list));
                                }
                                d
                            })
                    })
                    .collect()
            };
            let j = json!({
                "result": if verified { "verified" } else { "differs" },
                "link": opts.address.to_string(),
                "firmware": v.firmware,
                "system": v.peer.system,
                "component": v.peer.component,
                "items_sent": mission_report.map_or(0, |r| r.sent.len()),
                "items_read_back": mission_report.map_or(0, |r| r.read_back.len()),
                "differences": tagged(|r| json!(r.verify.differences)),
                "normalized": tagged(|r| json!(r.verify.normalized)),
                "lists": lists_json,
            });
            outln!("{}", serde_json::to_string_pretty(&j).unwrap_or_default())?;
        } else {
            for r in &reports {
                for n in &r.verify.normalized {
                    outln!(
                        "normalized: {} item {} {}: {} -> {} ({})",
                        r.list,
                        n.seq,
                        n.field,
                        n.sent,
                        n.read_back,
                        n.why
                    )?;
                }
            }
            for r in reports.iter().filter(|r| r.verify.verified()) {
                let what = match r.list {
                    MissionList::Mission => {
                        let home = if v.firmware.home_is_item_zero() {
                            " plus home at seq 0"
                        } else {
                            ""
                        };
                        format!("{} mission items{home}", mission.items.len())
                    }
                    MissionList::Fence => format!("{} fence items", r.sent.len()),
                    MissionList::Rally => format!("{} rally points", r.sent.len()),
                };
                outln!(
                    "verified: {what} on system {} ({:?}) read back as sent \
                     ({:.1} s, {} retries)",
                    v.peer.system,
                    v.firmware,
                    (r.upload.elapsed_ms + r.download.elapsed_ms) / 1e3,
                    r.upload.retries + r.download.retries
                )?;
            }
        }
        if !verified {
            let bad: Vec<&ListReport> = reports.iter().filter(|r| !r.verify.verified()).collect();
            let text: Vec<String> = bad
                .iter()
                .map(|r| format!("{} list:\n{}", r.list, r.verify.describe()))
                .collect();
            let held: Vec<&str> = bad
                .iter()
                .map(|r| match r.list {
                    MissionList::Mission => "the mission",
                    MissionList::Fence => "the fence",
                    MissionList::Rally => "the rally points",
                })
                .collect();
            return Err(Failure::msg(
                Exit::Link,
                format!(
                    "the vehicle's read-back differs from the upload:\n{}\n\
                     The upload completed, so the vehicle now holds {} as read back: \
                     upload again or clear it before flying",
                    text.join("\n"),
                    held.join(" and ")
                ),
            ));
        }
        Ok(())
    })
}
