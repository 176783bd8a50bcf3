use thiserror::Error;

/// What can go wrong setting up or running a process's communication.
///
/// Every variant names the topic or setting involved: "cannot open sensors/gyro: the existing service
/// allows at most 1 publisher" is what the operator needs, not a bare enum value.
#[derive(Debug, Error)]
pub enum RuntimeError {
    #[error("configuration: {0}")]
    Config(#[from] stair_config::ConfigError),
    #[error("invalid iceoryx2 setting {setting}: {reason}")]
    IpcSetting { setting: &'static str, reason: String },
    #[error("cannot create the iceoryx2 node {name:?}: {reason}")]
    Node { name: String, reason: String },
    #[error("cannot open topic {topic}: {reason}")]
    OpenTopic { topic: &'static str, reason: String },
    #[error("cannot create a {port} on topic {topic}: {reason}")]
    CreatePort {
        topic: &'static str,
        port: &'static str,
        reason: String,
    },
    #[error("cannot send on topic {topic}: {reason}")]
    Send { topic: &'static str, reason: String },
    #[error("cannot receive from topic {topic}: {reason}")]
    Receive { topic: &'static str, reason: String },
    #[error("event loop: {0}")]
    WaitSet(String),
    #[error("clock: {0}")]
    Clock(#[from] crate::clock::TimeScaleError),
}

/// Formats an iceoryx2 error with its variant name, which is the most specific text iceoryx2 gives.
pub(crate) fn reason(e: impl core::fmt::Debug) -> String {
    let text = format!("{e:?}");
    let explain = if text.contains("IncompatibleTypes") {
        "the existing service carries a different message type"
    } else if text.contains("ExceedsMaxNumberOfPublishers") || text.contains("ExceedsMaxSupportedPublishers")
    {
        "the service allows no further publisher (another process already publishes)"
    } else if text.contains("ExceedsMaxNumberOfSubscribers")
        || text.contains("ExceedsMaxSupportedSubscribers")
    {
        "the service allows no further subscriber"
    } else if text.contains("DoesNotSupportRequested") {
        "the existing service was created with smaller limits than this process needs"
    } else {
        return text;
    };
    format!("{explain} ({text})")
}
