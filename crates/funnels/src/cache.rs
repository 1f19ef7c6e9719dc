//! A persistent cache of verified funnels, keyed by (predecessor, region, action) as in the
//! paper (Sec. IV-B: "re-using any partial results"), stored as JSON and written atomically.

use crate::builder::Funnel;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Cache key: predecessor region (None = initial, the paper's True), current region, action.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct CacheKey {
    /// π_i (None when the transition starts an execution).
    pub predecessor: Option<String>,
    /// π_j.
    pub region: String,
    /// π_ak (the activation / target region).
    pub action: String,
}

impl CacheKey {
    /// A key.
    pub fn new(predecessor: Option<&str>, region: &str, action: &str) -> Self {
        CacheKey {
            predecessor: predecessor.map(str::to_string),
            region: region.to_string(),
            action: action.to_string(),
        }
    }
    fn text(&self) -> String {
        format!(
            "{}|{}|{}",
            self.predecessor.as_deref().unwrap_or("True"),
            self.region,
            self.action
        )
    }
}

#[derive(Serialize, Deserialize)]
struct File {
    fingerprint: String,
    entries: BTreeMap<String, (CacheKey, Funnel)>,
}

/// Verified funnels by key. Entries are valid only for the map, robot and settings whose
/// fingerprint ([`crate::FunnelBuilder::fingerprint`]) they were built with; a file with another
/// fingerprint is ignored on open.
///
/// ```
/// use funnels::cache::{CacheKey, FunnelCache};
/// let dir = std::env::temp_dir().join(format!("funnels-doc-{}", std::process::id()));
/// let path = dir.join("cache.json");
/// let mut c = FunnelCache::open(&path, "fp").unwrap();
/// let map = workspace::Map::from_toml_str(
///     r#"regions = [{ name = "r1", points = [[0, 0], [1, 0], [1, 1], [0, 1]] }]"#, "m.toml").unwrap();
/// let robot = funnels::Unicycle::new(0.5, 1.0);
/// assert!(c.get(&CacheKey::new(None, "r1", "target1"), &map, &robot).is_none());
/// c.save().unwrap();
/// assert!(path.exists());
/// # std::fs::remove_dir_all(&dir).ok();
/// ```
pub struct FunnelCache {
    path: PathBuf,
    fingerprint: String,
    entries: BTreeMap<String, (CacheKey, Funnel)>,
}

impl FunnelCache {
    /// Open (or start) the cache at `path` for the given fingerprint.
    pub fn open(path: impl AsRef<Path>, fingerprint: &str) -> std::io::Result<Self> {
        let path = path.as_ref().to_path_buf();
        let mut entries = BTreeMap::new();
        if path.exists() {
            let text = std::fs::read_to_string(&path)?;
            let f: File = serde_json::from_str(&text).map_err(|e| {
                std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    format!("{}: {e}", path.display()),
                )
            })?;
            if f.fingerprint == fingerprint {
                entries = f.entries;
            }
        }
        Ok(FunnelCache {
            path,
            fingerprint: fingerprint.to_string(),
            entries,
        })
    }
    /// The funnel for a key, re-proved on `map` for `robot` ([`Funnel::prove`]): nothing read
    /// from the file is trusted; an entry that does not prove is not returned.
    pub fn get(
        &self,
        key: &CacheKey,
        map: &workspace::Map,
        robot: &crate::Unicycle,
    ) -> Option<&Funnel> {
        self.entries
            .get(&key.text())
            .map(|e| &e.1)
            .filter(|f| f.prove(map, robot).is_ok())
    }
    /// Store a funnel.
    pub fn insert(&mut self, key: CacheKey, funnel: Funnel) {
        self.entries.insert(key.text(), (key, funnel));
    }
    /// Number of entries.
    pub fn len(&self) -> usize {
        self.entries.len()
    }
    /// No entries?
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
    /// Write the cache: to a temporary file in the same folder, then rename (atomic).
    pub fn save(&self) -> std::io::Result<()> {
        if let Some(d) = self.path.parent() {
            std::fs::create_dir_all(d)?;
        }
        let f = File {
            fingerprint: self.fingerprint.clone(),
            entries: self.entries.clone(),
        };
        let text = serde_json::to_string(&f).map_err(std::io::Error::other)?;
        let tmp = self
            .path
            .with_extension(format!("tmp.{}", std::process::id()));
        std::fs::write(&tmp, text)?;
        std::fs::rename(&tmp, &self.path)
    }
}
