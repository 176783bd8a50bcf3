//! `extends = "OTHER.toml"`: a configuration file that is another one with a few keys changed.
//!
//! A scenario that differs from the paper's staircase only in its number of steps, or a profile that
//! changes three controller gains, should say only that, so a reader sees the difference and a
//! change to the base reaches every file built on it. The overlay's tables merge into the base's
//! key by key; any other value (a number, a string, an array) replaces the base's. The base path is
//! relative to the extending file, and a base may itself extend another.

use std::path::{Path, PathBuf};

use toml::{Table, Value};

use crate::ConfigError;

/// The key that names the base file.
pub const EXTENDS_KEY: &str = "extends";

/// Longer chains than this are taken for a cycle.
const MAX_DEPTH: usize = 8;

/// `text` (the contents of `file`) with its `extends` chain merged in, or `None` when it extends
/// nothing (the caller then parses `text` itself, so its errors point into the file as written).
pub(crate) fn resolve(file: &Path, text: &str) -> Result<Option<String>, ConfigError> {
    if !text.contains(EXTENDS_KEY) {
        return Ok(None);
    }
    let table: Table = text.parse().map_err(|e| ConfigError::syntax(file, &e))?;
    if !table.contains_key(EXTENDS_KEY) {
        return Ok(None);
    }
    let merged = merged_table(file, table, 0)?;
    Ok(Some(toml::to_string(&merged).map_err(|e| {
        ConfigError::schema(file, EXTENDS_KEY, &format!("merged file not writable: {e}"))
    })?))
}

/// `table` (read from `file`) over the base it extends, recursively.
fn merged_table(file: &Path, mut table: Table, depth: usize) -> Result<Table, ConfigError> {
    let Some(base) = table.remove(EXTENDS_KEY) else {
        return Ok(table);
    };
    let Value::String(base) = base else {
        return Err(ConfigError::schema(
            file,
            EXTENDS_KEY,
            "must be a file name (a string)",
        ));
    };
    if depth >= MAX_DEPTH {
        return Err(ConfigError::schema(
            file,
            EXTENDS_KEY,
            &format!("more than {MAX_DEPTH} files extend one another (a cycle?)"),
        ));
    }
    let base_path: PathBuf = file.parent().unwrap_or(Path::new(".")).join(&base);
    let base_text = std::fs::read_to_string(&base_path).map_err(|e| ConfigError::io(&base_path, e))?;
    let base_table: Table = base_text
        .parse()
        .map_err(|e| ConfigError::syntax(&base_path, &e))?;
    let mut merged = merged_table(&base_path, base_table, depth + 1)?;
    merge_into(&mut merged, table);
    Ok(merged)
}

/// Overlay's tables merge key by key; its other values replace the base's.
fn merge_into(base: &mut Table, overlay: Table) {
    for (key, value) in overlay {
        match (base.get_mut(&key), value) {
            (Some(Value::Table(b)), Value::Table(o)) => merge_into(b, o),
            (_, v) => {
                base.insert(key, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir() -> PathBuf {
        let d = std::env::temp_dir().join(format!(
            "stair-extends-{}-{:?}",
            std::process::id(),
            std::thread::current().id()
        ));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn an_overlay_changes_only_its_own_keys() {
        let d = dir();
        std::fs::write(
            d.join("base.toml"),
            "top = 1\n[a]\nx = 1\ny = [1, 2]\n[a.b]\nz = 3\n",
        )
        .unwrap();
        let over = "extends = \"base.toml\"\n[a]\ny = [7]\n[a.b]\nw = 4\n";
        let text = resolve(&d.join("over.toml"), over).unwrap().expect("extends");
        let t: Table = text.parse().unwrap();
        assert_eq!(t["top"].as_integer(), Some(1));
        assert_eq!(t["a"]["x"].as_integer(), Some(1));
        assert_eq!(
            t["a"]["y"].as_array().map(|a| a.len()),
            Some(1),
            "arrays are replaced"
        );
        assert_eq!(t["a"]["b"]["z"].as_integer(), Some(3));
        assert_eq!(t["a"]["b"]["w"].as_integer(), Some(4));
        assert!(!t.contains_key(EXTENDS_KEY));
        std::fs::remove_dir_all(d).unwrap();
    }

    #[test]
    fn a_chain_merges_in_order_and_a_cycle_is_refused() {
        let d = dir();
        std::fs::write(d.join("a.toml"), "v = 1\nw = 1\n").unwrap();
        std::fs::write(d.join("b.toml"), "extends = \"a.toml\"\nv = 2\n").unwrap();
        let text = resolve(&d.join("c.toml"), "extends = \"b.toml\"\nw = 3\n")
            .unwrap()
            .unwrap();
        let t: Table = text.parse().unwrap();
        assert_eq!((t["v"].as_integer(), t["w"].as_integer()), (Some(2), Some(3)));

        std::fs::write(d.join("loop.toml"), "extends = \"loop.toml\"\n").unwrap();
        let e = resolve(&d.join("loop.toml"), "extends = \"loop.toml\"\n").unwrap_err();
        assert!(e.to_string().contains("extends: more than"), "{e}");
        std::fs::remove_dir_all(d).unwrap();
    }

    #[test]
    fn a_missing_base_names_the_base_file() {
        let d = dir();
        let e = resolve(&d.join("x.toml"), "extends = \"nowhere.toml\"\n").unwrap_err();
        assert_eq!(e.file, d.join("nowhere.toml"));
        let e = resolve(&d.join("x.toml"), "extends = 3\n").unwrap_err();
        assert!(
            e.to_string().ends_with("extends: must be a file name (a string)"),
            "{e}"
        );
        std::fs::remove_dir_all(d).unwrap();
    }

    #[test]
    fn a_file_without_extends_is_left_as_written() {
        assert!(resolve(Path::new("x.toml"), "a = 1\n").unwrap().is_none());
        assert!(
            resolve(Path::new("x.toml"), "# extends nothing\na = 1\n")
                .unwrap()
                .is_none()
        );
    }
}
