//! What every node needs: its ROS node, a readiness poll, throttled logs, `/diagnostics`.

use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::mio1::{Events, Poll};
use ros2_client::{Context, Node, Publisher, Subscription};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::diagnostic_msgs::DiagnosticArray;
use skytrack_ros::diagnostics::{Totals, report};
use skytrack_ros::live::{advertise, publish};
use skytrack_ros::{DIAGNOSTICS_TOPIC, DdsEnv, qos};
use tracing::warn;

use crate::{NodeSummary, NodesError};

/// A participant and one ROS node on it.
pub(crate) struct RosNode {
    /// Owns the participant; dropping it would end the node.
    _context: Context,
    pub node: Node,
    pub name: String,
}

impl RosNode {
    pub fn new(env: &DdsEnv, name: &str) -> Result<Self, NodesError> {
        let context = env.context()?;
        let node = skytrack_ros::live::new_node(&context, name)?;
        Ok(Self {
            _context: context,
            node,
            name: name.to_owned(),
        })
    }
}

pub(crate) const POLL_TIMEOUT: Duration = Duration::from_millis(20);

/// Waits until a registered reader may have data (or the timeout); interrupted waits are retries.
pub(crate) fn wait(poll: &mut Poll, events: &mut Events) -> Result<(), NodesError> {
    match poll.poll(events, Some(POLL_TIMEOUT)) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => Ok(()),
        Err(e) => Err(NodesError::Poll(e)),
    }
}

/// Everything a reader holds now; an undecodable sample is counted and logged (throttled).
pub(crate) fn drain<M>(
    sub: &Subscription<M>,
    topic: &str,
    bad: &mut u64,
    log: &mut Throttle,
) -> Vec<M>
where
    M: 'static + serde::de::DeserializeOwned,
{
    let mut out = Vec::new();
    loop {
        match sub.take() {
            Ok(Some((m, _info))) => out.push(m),
            Ok(None) => break,
            Err(e) => {
                *bad += 1;
                if let Some(more) = log.ready() {
                    warn!("cannot read a sample on {topic}: {e:?}{}", more_note(more));
                }
                break;
            }
        }
    }
    out
}

pub(crate) use skytrack_pipeline::throttle::{Throttle, more_note};

/// The node's `/diagnostics`, once a period, from its running totals.
pub(crate) struct Diagnostics {
    writer: Publisher<DiagnosticArray>,
    node: String,
    input: String,
    period: Duration,
    last: Instant,
    reported: Totals,
    started: Instant,
    log: Throttle,
}

impl Diagnostics {
    pub fn new(
        node: &mut RosNode,
        input_topic: &str,
        period: Duration,
    ) -> Result<Self, NodesError> {
        Ok(Self {
            writer: advertise(&mut node.node, DIAGNOSTICS_TOPIC, &qos::default_profile())?,
            node: node.name.clone(),
            input: input_topic.to_owned(),
            period,
            last: Instant::now(),
            reported: Totals::default(),
            started: Instant::now(),
            log: Throttle::default(),
        })
    }

    /// Publishes when a period has passed since the last report.
    pub fn tick(&mut self, now: &Totals) {
        let since = self.last.elapsed();
        if since < self.period {
            return;
        }
        let array = report(
            Time::now(),
            &self.node,
            &self.input,
            now,
            &self.reported,
            since,
        );
        if let Err(e) = publish(&self.writer, DIAGNOSTICS_TOPIC, array)
            && let Some(more) = self.log.ready()
        {
            warn!("{e}{}", more_note(more));
        }
        self.reported = *now;
        self.last = Instant::now();
    }

    pub fn summary(&self, t: &Totals) -> NodeSummary {
        NodeSummary {
            received: t.images,
            processed: t.processed,
            skipped: t.skipped,
            failed: t.failed,
            dropped: t.dropped,
            unpaired: t.unpaired,
            seconds: self.started.elapsed().as_secs_f64(),
        }
    }
}

/// Publishes, logging (throttled) instead of failing: a slow or gone reader must not stop the node.
pub(crate) fn send<M: skytrack_msgs::RosMessage>(
    w: &Publisher<M>,
    topic: &str,
    m: M,
    log: &mut Throttle,
) {
    if let Err(e) = publish(w, topic, m)
        && let Some(more) = log.ready()
    {
        warn!("{e}{}", more_note(more));
    }
}
