//! Options shared by `upload`, `download` and `clear`, and turning them into a
//! connected [`Link`] with the right exit codes.

use std::io::IsTerminal;
use std::time::Duration;

use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};

use crate::error::{CliResult, Exit, Failure};
use crate::link::{
    Link, LinkAddress, LinkError, LinkOptions, MissionList, Progress, SigningKey, Timing,
};
use crate::mission::Firmware;

/// `--only`: one of the vehicle's three lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ListChoice {
    Mission,
    Fence,
    Rally,
}

impl From<ListChoice> for MissionList {
    fn from(c: ListChoice) -> Self {
        match c {
            ListChoice::Mission => MissionList::Mission,
            ListChoice::Fence => MissionList::Fence,
            ListChoice::Rally => MissionList::Rally,
        }
    }
}

/// `--firmware`: tell PX4 from ArduPilot by the heartbeat, or say which it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FirmwareChoice {
    Auto,
    Px4,
    #[value(name = "ardupilot")]
    ArduPilot,
}

#[derive(Debug, Args)]
pub struct LinkArgs {
    /// Where the vehicle is: udpin:HOST:PORT (listen; e.g. udpin:0.0.0.0:14550),
    /// udpout:HOST:PORT, tcpout:HOST:PORT (ArduPilot SITL: tcpout:127.0.0.1:5760) or
    /// serial:DEVICE:BAUD (serial:/dev/ttyUSB0:57600).
    #[arg(long, value_name = "ADDR")]
    pub link: String,
    /// Which autopilot; `auto` reads HEARTBEAT.autopilot.
    #[arg(long, value_enum, default_value = "auto")]
    pub firmware: FirmwareChoice,
    /// Seconds to wait for the vehicle's heartbeat.
    #[arg(long = "timeout", value_name = "S", default_value_t = 10.0)]
    pub timeout_s: f64,
    /// The vehicle's MAVLink system id, when several share the link.
    #[arg(long)]
    pub target_system: Option<u8>,
    /// MAVLink 2 signing: 64 hex digits, or a passphrase (SHA-256, as MAVProxy's
    /// `signing setup`). Unsigned answers are then ignored.
    #[arg(long, value_name = "HEX|PASSPHRASE")]
    pub signing_key: Option<String>,
    /// Step timeout in milliseconds before a round trip is measured (QGC/MAVSDK use
    /// 1500); from then on it follows the measured round trip.
    #[arg(
        long = "step-timeout-ms",
        value_name = "MS",
        default_value_t = 1500,
        hide = true
    )]
    pub step_timeout_ms: u64,
}

impl LinkArgs {
    /// Validate the options (exit 2 for a malformed address or value).
    pub fn options(&self) -> CliResult<LinkOptions> {
        let address: LinkAddress = self
            .link
            .parse()
            .map_err(|e| Failure::new(Exit::Usage, e))?;
        if !(self.timeout_s.is_finite() && self.timeout_s > 0.0 && self.timeout_s < 1e6) {
            return Err(Failure::msg(
                Exit::Usage,
                format!(
                    "--timeout must be a positive number of seconds, not {}",
                    self.timeout_s
                ),
            ));
        }
        if self.step_timeout_ms == 0 {
            return Err(Failure::msg(
                Exit::Usage,
                "--step-timeout-ms must be positive",
            ));
        }
        let signing = match &self.signing_key {
            Some(k) => Some(SigningKey::parse(k).map_err(|e| Failure::msg(Exit::Usage, e))?),
            None => None,
        };
        let mut o = LinkOptions::new(address);
        o.heartbeat_timeout = Duration::from_secs_f64(self.timeout_s);
        o.target_system = self.target_system;
        o.firmware = match self.firmware {
            FirmwareChoice::Auto => None,
            FirmwareChoice::Px4 => Some(Firmware::Px4),
            FirmwareChoice::ArduPilot => Some(Firmware::ArduPilot),
        };
        o.signing = signing;
        // The backed-off timeout stays within 4 initial ones (6 s for the default
        // 1.5 s), so a shorter initial timeout also bounds how long a step can take.
        o.timing = Timing {
            step_timeout: Duration::from_millis(self.step_timeout_ms),
            max_step_timeout: Duration::from_millis(self.step_timeout_ms.saturating_mul(4)),
            ..Timing::default()
        };
        Ok(o)
    }
}

/// A runtime for one command (the link needs only one thread).
pub fn runtime() -> CliResult<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| Failure::msg(Exit::Link, format!("cannot start the async runtime: {e}")))
}

/// Every link failure is exit 5.
pub fn link_failure(e: LinkError) -> Failure {
    Failure::new(Exit::Link, e)
}

/// Connect, reporting which vehicle was found on stderr.
pub async fn connect(opts: &LinkOptions, quiet: bool) -> CliResult<Link> {
    let link = Link::connect(opts).await.map_err(link_failure)?;
    let v = link.vehicle();
    if !quiet {
        errln!(
            "vehicle: system {} component {} on {}, {:?} (autopilot {}, MAV_TYPE {})",
            v.peer.system,
            v.peer.component,
            opts.address,
            v.firmware,
            v.autopilot,
            v.vehicle_type
        );
    }
    Ok(link)
}

/// An item progress bar on a terminal; nothing otherwise (or with `quiet`).
pub fn progress_bar(what: &str, quiet: bool) -> Option<ProgressBar> {
    if quiet || !std::io::stderr().is_terminal() {
        return None;
    }
    let pb = ProgressBar::new(0);
    pb.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} items{msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    Some(pb)
}

/// The progress callback for a bar (or a no-op): the list, items done / total and
/// the resends so far.
pub fn on_progress<'a>(pb: &'a Option<ProgressBar>, what: &'a str) -> impl FnMut(Progress) + 'a {
    move |p: Progress| {
        if let Some(pb) = pb {
            pb.set_prefix(format!("{what} {}", p.list));
            pb.set_length(p.total as u64);
            pb.set_position(p.done as u64);
            if p.retries > 0 {
                pb.set_message(format!(", {} retries", p.retries));
            } else {
                pb.set_message("");
            }
        }
    }
}

/// A transfer's statistics as JSON (time, retries, measured round trip).
pub fn stats_json(s: &crate::link::TransferStats) -> serde_json::Value {
    serde_json::json!({
        "elapsed_ms": (s.elapsed_ms * 10.0).round() / 10.0,
        "retries": s.retries,
        "rtt_ms": s.rtt_ms.map(|r| (r * 100.0).round() / 100.0),
        "step_timeout_ms": (s.step_timeout_ms * 10.0).round() / 10.0,
    })
}

/// Whether a failure of `list` means the vehicle has no such list (it answered
/// MAV_MISSION_UNSUPPORTED): fence and rally are then skipped unless asked for.
pub fn unsupported_list(e: &LinkError) -> bool {
    use crate::link::ProtocolError;
    use mavlink::dialects::ardupilotmega::MavMissionResult;
    matches!(
        e,
        LinkError::List {
            source: ProtocolError::Refused {
                result: MavMissionResult::MAV_MISSION_UNSUPPORTED,
                ..
            },
            ..
        }
    )
}

/// After an operation: say so if other vehicles share the link.
pub fn note_other_vehicles(link: &Link) {
    let others = link.other_vehicles();
    if !others.is_empty() {
        errln!(
            "note: other vehicles on this link: systems {others:?}; this used system {} \
             (choose with --target-system)",
            link.vehicle().peer.system
        );
    }
}
