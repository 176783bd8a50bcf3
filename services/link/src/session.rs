//! The Zenoh configurations of the link and of its clients, built in one place so both ends
//! agree: TCP endpoints only, no multicast or gossip scouting (a robot never announces itself on
//! a network it was not told about), and user-password authentication on every session.

use std::path::Path;

use anyhow::Context;
use stair_config::{ConfigError, Violation};

/// A ground station's identity: the first `user:password` line of a file.
#[derive(Clone, PartialEq, Eq)]
pub struct Credentials {
    pub user: String,
    pub password: String,
}

impl std::fmt::Debug for Credentials {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Credentials")
            .field("user", &self.user)
            .finish_non_exhaustive()
    }
}

impl Credentials {
    /// The first non-empty, non-comment line of `text` as `user:password`.
    pub fn parse(text: &str) -> Option<Self> {
        let line = text
            .lines()
            .map(str::trim)
            .find(|l| !l.is_empty() && !l.starts_with('#'))?;
        let (user, password) = line.split_once(':')?;
        (!user.is_empty() && !password.is_empty()).then(|| Self {
            user: user.to_string(),
            password: password.to_string(),
        })
    }

    pub fn from_file(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading credentials {}", path.display()))?;
        Self::parse(&text).with_context(|| format!("{}: expected a line user:password", path.display()))
    }
}

/// Checks a user-password dictionary before Zenoh reads it, so a robot that would let nobody
/// in says why, naming the file (a configuration error: exit code 3, not restarted by systemd):
/// at least one `user:password` line, no empty user or password.
pub fn check_dictionary(path: &Path) -> Result<usize, ConfigError> {
    let refuse = |key: String, reason: String| ConfigError::invalid(path, vec![Violation { key, reason }]);
    let text = std::fs::read_to_string(path).map_err(|e| {
        refuse(
            ".".into(),
            format!(
                "cannot read the link's user-password dictionary ({e}): user:password lines, one per \
                 ground station; the link never serves unauthenticated clients"
            ),
        )
    })?;
    let mut users = 0;
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match line.split_once(':') {
            Some((u, p)) if !u.is_empty() && !p.is_empty() => users += 1,
            _ => return Err(refuse(format!("line {}", i + 1), "expected user:password".into())),
        }
    }
    if users == 0 {
        return Err(refuse(
            ".".into(),
            "no user:password line: nobody could connect".into(),
        ));
    }
    Ok(users)
}

fn base(mode: &str) -> anyhow::Result<zenoh::Config> {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, key: &str, value: &str| {
        c.insert_json5(key, value)
            .map_err(|e| anyhow::anyhow!("zenoh config {key} = {value}: {e}"))
    };
    set(&mut c, "mode", &format!("{mode:?}"))?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", "false")?;
    // Zenoh's own admin space would answer `**` queries with the session's configuration.
    set(&mut c, "adminspace/enabled", "false")?;
    Ok(c)
}

fn json_list(items: &[String]) -> String {
    serde_json::to_string(items).expect("strings serialise")
}

/// The link's session: a peer listening on `listen`, letting in only the users of `dictionary`.
pub fn link_config(listen: &[String], dictionary: &Path) -> anyhow::Result<zenoh::Config> {
    check_dictionary(dictionary)?;
    let mut c = base("peer")?;
    let dict = serde_json::to_string(&dictionary.display().to_string())?;
    for (key, value) in [
        ("listen/endpoints", json_list(listen)),
        ("transport/auth/usrpwd/dictionary_file", dict),
    ] {
        c.insert_json5(key, &value)
            .map_err(|e| anyhow::anyhow!("zenoh config {key} = {value}: {e}"))?;
    }
    Ok(c)
}

/// A ground station's session: a peer connecting to every robot of `connect` (and reconnecting,
/// every second at most, when a link drops), presenting `credentials` when given.
pub fn ground_config(connect: &[String], credentials: Option<&Credentials>) -> anyhow::Result<zenoh::Config> {
    let retry = (
        "connect/retry",
        "{period_init_ms: 200, period_max_ms: 1000, period_increase_factor: 2}".to_string(),
    );
    ground("peer", connect, credentials, Some(retry))
}

/// A one-shot client's session (`stairctl status --remote`): a client of the first robot of
/// `connect` that answers, failing at once when none does or the credentials are refused.
pub fn client_config(connect: &[String], credentials: Option<&Credentials>) -> anyhow::Result<zenoh::Config> {
    ground("client", connect, credentials, None)
}

fn ground(
    mode: &str,
    connect: &[String],
    credentials: Option<&Credentials>,
    extra: Option<(&'static str, String)>,
) -> anyhow::Result<zenoh::Config> {
    let mut c = base(mode)?;
    let mut entries = vec![("connect/endpoints", json_list(connect))];
    entries.extend(extra);
    if let Some(cr) = credentials {
        entries.push(("transport/auth/usrpwd/user", serde_json::to_string(&cr.user)?));
        entries.push((
            "transport/auth/usrpwd/password",
            serde_json::to_string(&cr.password)?,
        ));
    }
    for (key, value) in entries {
        c.insert_json5(key, &value)
            .map_err(|e| anyhow::anyhow!("zenoh config {key}: {e}"))?;
    }
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn credentials_are_the_first_user_password_line() {
        let c = Credentials::parse("# ground\n\n ops:s3cret:with-colon \n").unwrap();
        assert_eq!(
            (c.user.as_str(), c.password.as_str()),
            ("ops", "s3cret:with-colon")
        );
        assert!(Credentials::parse("ops:").is_none());
        assert!(Credentials::parse(":pw").is_none());
        assert!(!format!("{c:?}").contains("s3cret"), "never logged");
    }

    #[test]
    fn a_dictionary_that_lets_nobody_in_is_an_error_naming_the_file() {
        let dir = std::env::temp_dir().join(format!("stair-link-dict-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("d");
        std::fs::write(&f, "\n").unwrap();
        assert!(
            check_dictionary(&f)
                .unwrap_err()
                .to_string()
                .contains("no user:password")
        );
        std::fs::write(&f, "a:b\nbroken\n").unwrap();
        assert!(check_dictionary(&f).unwrap_err().to_string().contains("line 2"));
        std::fs::write(&f, "a:b\nc:d\n").unwrap();
        assert_eq!(check_dictionary(&f).unwrap(), 2);
        assert!(link_config(&["tcp/127.0.0.1:7447".into()], &f).is_ok());
        let missing = check_dictionary(&dir.join("none")).unwrap_err();
        assert!(
            format!("{missing:#}").contains("never serves unauthenticated"),
            "{missing:#}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_ground_config_takes_endpoints_and_credentials() {
        let cr = Credentials::parse("ops:pw").unwrap();
        ground_config(&["tcp/127.0.0.1:7447".into()], Some(&cr)).unwrap();
        assert!(ground_config(&["tcp/127.0.0.1:7447".into()], None).is_ok());
        assert!(client_config(&["tcp/127.0.0.1:7447".into()], Some(&cr)).is_ok());
    }
}
