//! The artifact store: each job's files under its prefix in an object store
//! (`jobs/<id>/input`, `jobs/<id>/init.safetensors` for a job that starts from another's
//! field, `jobs/<id>/results/<attempt>/<name>`), through the `object_store` crate: a local
//! directory (the default, the data directory) or any S3-compatible bucket.
//!
//! What becomes visible is whole: on the local backend files are fsynced and renamed into
//! place, an S3 object appears when its (multipart) upload completes. Each attempt writes
//! its results under its own prefix and the job row records the prefix of the attempt that
//! finished it, so a reader never sees half an artifact nor a mix of two attempts.
//!
//! Uploads are received into `staging/` on local disk (under the local store's directory,
//! so that committing is a rename; under the data directory with S3), and a remote store's
//! fits read and write their files under the data directory's `work/`.

use bytes::Bytes;
use futures::stream::{BoxStream, StreamExt as _, TryStreamExt as _};
use object_store::aws::AmazonS3Builder;
use object_store::local::LocalFileSystem;
use object_store::path::Path as ObjectPath;
use object_store::prefix::PrefixStore;
use object_store::{ObjectStore, PutPayload};
use std::io;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Arc;
use tokio::io::AsyncWriteExt as _;

/// Result files a client may download.
pub const RESULT_FILES: [&str; 7] =
    ["normals.ply", "denoised.ply", "mesh.ply", "mesh.obj", "field.safetensors", "summary.json", crate::preview::PREVIEW_FILE];

/// Where job files are kept.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StoreUrl {
    /// A local directory.
    Local(PathBuf),
    /// An S3-compatible bucket and key prefix (`s3://bucket/prefix`), configured by the
    /// standard `AWS_*` variables (`AWS_ENDPOINT_URL`, `AWS_ALLOW_HTTP`, credentials, region).
    S3 {
        /// Bucket name.
        bucket: String,
        /// Key prefix inside the bucket (may be empty).
        prefix: String,
    },
}

impl FromStr for StoreUrl {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if let Some(rest) = s.strip_prefix("s3://") {
            let (bucket, prefix) = rest.split_once('/').unwrap_or((rest, ""));
            if bucket.is_empty() {
                return Err(format!("store URL `{s}` names no bucket (s3://bucket/prefix)"));
            }
            return Ok(Self::S3 { bucket: bucket.to_owned(), prefix: prefix.trim_matches('/').to_owned() });
        }
        let path = s.strip_prefix("file://").unwrap_or(s);
        if path.is_empty() || path.contains("://") {
            return Err(format!("store URL `{s}` is neither a directory nor s3://bucket/prefix"));
        }
        Ok(Self::Local(PathBuf::from(path)))
    }
}

impl<'de> serde::Deserialize<'de> for StoreUrl {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?.parse().map_err(serde::de::Error::custom)
    }
}

impl StoreUrl {
    /// True for a store that several hosts can share (S3).
    pub fn is_shared(&self) -> bool {
        matches!(self, Self::S3 { .. })
    }
}

/// Files of jobs in one object store.
#[derive(Debug, Clone)]
pub struct ArtifactStore {
    objects: Arc<dyn ObjectStore>,
    /// The directory whose files are the objects, for the local backend.
    local_root: Option<PathBuf>,
    /// Local working space (`staging/`, `work/`).
    scratch: PathBuf,
}

/// The local files of one attempt: its input, and the folder its results are written to.
#[derive(Debug)]
pub struct Workspace {
    /// The uploaded cloud.
    pub input: PathBuf,
    /// Where the fit writes its results.
    pub results: PathBuf,
    /// The results' prefix in the store.
    pub prefix: String,
    /// A downloaded copy to remove afterwards (remote stores).
    temporary: Option<PathBuf>,
}

impl Drop for Workspace {
    fn drop(&mut self) {
        if let Some(dir) = &self.temporary {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

/// A stored file opened for reading.
pub struct StoredFile {
    /// Its size in bytes.
    pub size: u64,
    /// Its content.
    pub chunks: BoxStream<'static, io::Result<Bytes>>,
}

fn object_error(e: object_store::Error) -> io::Error {
    match e {
        object_store::Error::NotFound { .. } => io::Error::new(io::ErrorKind::NotFound, e.to_string()),
        other => io::Error::other(other.to_string()),
    }
}

fn job_prefix(id: &str) -> String {
    format!("jobs/{id}")
}

/// The prefix of the results of `attempt` of job `id`.
pub fn results_prefix(id: &str, attempt: i64) -> String {
    format!("jobs/{id}/results/{attempt}")
}

/// The prefix of results of jobs finished before attempts had prefixes of their own.
fn legacy_results_prefix(id: &str) -> String {
    format!("jobs/{id}/results")
}

impl ArtifactStore {
    /// Opens the store at `url`, with `scratch` (the data directory) as local working space;
    /// creates what a local store needs and clears stale staging and work files.
    pub fn open(url: &StoreUrl, scratch: &Path) -> io::Result<Self> {
        let (objects, local_root): (Arc<dyn ObjectStore>, _) = match url {
            StoreUrl::Local(root) => {
                std::fs::create_dir_all(root.join("jobs"))?;
                let fs = LocalFileSystem::new_with_prefix(root).map_err(object_error)?;
                (Arc::new(fs), Some(root.clone()))
            }
            StoreUrl::S3 { bucket, prefix } => {
                let s3 = AmazonS3Builder::from_env().with_bucket_name(bucket).build().map_err(object_error)?;
                if prefix.is_empty() {
                    (Arc::new(s3), None)
                } else {
                    (Arc::new(PrefixStore::new(s3, prefix.as_str())), None)
                }
            }
        };
        let store = Self { objects, local_root, scratch: scratch.to_owned() };
        for dir in [store.staging_dir(), store.scratch.join("work")] {
            if dir.exists() {
                std::fs::remove_dir_all(&dir)?;
            }
            std::fs::create_dir_all(dir)?;
        }
        Ok(store)
    }

    fn staging_dir(&self) -> PathBuf {
        self.local_root.as_deref().unwrap_or(&self.scratch).join("staging")
    }

    /// A fresh path in the staging area for an upload in flight.
    pub fn staging_path(&self) -> PathBuf {
        self.staging_dir().join(format!("{}.upload", uuid::Uuid::new_v4()))
    }

    /// Stores a checked, fsynced upload as job `id`'s input, with the field the job starts
    /// from when it has one, durably; the staged file is gone afterwards.
    pub async fn commit_input(&self, staged: &Path, id: &str, init: Option<Vec<u8>>) -> io::Result<()> {
        if let Some(root) = &self.local_root {
            let (dir, staged) = (root.join(job_prefix(id)), staged.to_owned());
            return tokio::task::spawn_blocking(move || {
                std::fs::create_dir_all(&dir)?;
                if let Some(bytes) = init {
                    lgsf_io::write_atomically(&dir.join("init.safetensors"), |w| io::Write::write_all(w, &bytes))?;
                }
                std::fs::rename(&staged, dir.join("input"))?;
                sync_dir(&dir)?;
                sync_dir(dir.parent().unwrap_or(&dir))
            })
            .await
            .map_err(io::Error::other)?;
        }
        if let Some(bytes) = init {
            self.objects.put(&format!("jobs/{id}/init.safetensors").into(), PutPayload::from(bytes)).await.map_err(object_error)?;
        }
        self.upload_file(staged, &format!("jobs/{id}/input")).await?;
        tokio::fs::remove_file(staged).await
    }

    /// Uploads a local file to `key`, streaming (multipart for large files); the object
    /// appears only when the upload completes.
    async fn upload_file(&self, path: &Path, key: &str) -> io::Result<()> {
        let mut file = tokio::fs::File::open(path).await?;
        let mut writer = object_store::buffered::BufWriter::new(self.objects.clone(), key.into());
        let written = match tokio::io::copy(&mut file, &mut writer).await {
            Ok(_) => writer.shutdown().await,
            Err(e) => Err(e),
        };
        if written.is_err() {
            let _ = writer.abort().await;
        }
        written
    }

    /// The field job `id` starts from, if it has one.
    pub async fn init_field(&self, id: &str) -> io::Result<Option<Bytes>> {
        self.read(&format!("jobs/{id}/init.safetensors")).await
    }

    /// Result `name` of a finished job whose row holds `prefix`.
    pub async fn result_bytes(&self, id: &str, prefix: Option<&str>, name: &str) -> io::Result<Option<Bytes>> {
        self.read(&format!("{}/{name}", prefix.map_or_else(|| legacy_results_prefix(id), str::to_owned))).await
    }

    async fn read(&self, key: &str) -> io::Result<Option<Bytes>> {
        match self.objects.get(&key.into()).await {
            Ok(found) => Ok(Some(found.bytes().await.map_err(object_error)?)),
            Err(object_store::Error::NotFound { .. }) => Ok(None),
            Err(e) => Err(object_error(e)),
        }
    }

    /// Opens result `name` of a finished job whose row holds `prefix`; `None` when it was
    /// not written or `name` is not a result file.
    pub async fn open_result(&self, id: &str, prefix: Option<&str>, name: &str) -> io::Result<Option<StoredFile>> {
        if !RESULT_FILES.contains(&name) {
            return Ok(None);
        }
        let key = format!("{}/{name}", prefix.map_or_else(|| legacy_results_prefix(id), str::to_owned));
        match self.objects.get(&key.into()).await {
            Ok(found) => Ok(Some(StoredFile {
                size: found.meta.size,
                chunks: found.into_stream().map_err(object_error).boxed(),
            })),
            Err(object_store::Error::NotFound { .. }) => Ok(None),
            Err(e) => Err(object_error(e)),
        }
    }

    /// Prepares the files of `attempt` of job `id`: its input (downloaded from a remote
    /// store) and an empty results folder.
    pub async fn workspace(&self, id: &str, attempt: i64) -> io::Result<Workspace> {
        let prefix = results_prefix(id, attempt);
        if let Some(root) = &self.local_root {
            let results = root.join(&prefix);
            // a released attempt with this number may have left files
            match tokio::fs::remove_dir_all(&results).await {
                Err(e) if e.kind() != io::ErrorKind::NotFound => return Err(e),
                _ => {}
            }
            return Ok(Workspace { input: root.join(job_prefix(id)).join("input"), results, prefix, temporary: None });
        }
        // a released attempt with this number may have stored some results
        self.remove_prefix(&prefix).await?;
        let dir = self.scratch.join("work").join(format!("{id}-{attempt}-{}", uuid::Uuid::new_v4()));
        let workspace = Workspace { input: dir.join("input"), results: dir.join("results"), prefix, temporary: Some(dir.clone()) };
        tokio::fs::create_dir_all(&dir).await?;
        let found = self.objects.get(&format!("jobs/{id}/input").into()).await.map_err(object_error)?;
        let mut chunks = found.into_stream();
        let mut file = tokio::fs::File::create(&workspace.input).await?;
        while let Some(chunk) = chunks.next().await {
            file.write_all(&chunk.map_err(object_error)?).await?;
        }
        file.flush().await?;
        Ok(workspace)
    }

    /// Makes a finished attempt's results part of the store (uploads them to a remote
    /// store; on the local backend they were written in place).
    pub async fn publish(&self, workspace: &Workspace) -> io::Result<()> {
        if self.local_root.is_some() {
            return Ok(());
        }
        let mut entries = tokio::fs::read_dir(&workspace.results).await?;
        while let Some(entry) = entries.next_entry().await? {
            let name = entry.file_name().to_string_lossy().into_owned();
            if entry.file_type().await?.is_file() {
                self.upload_file(&entry.path(), &format!("{}/{name}", workspace.prefix)).await?;
            }
        }
        Ok(())
    }

    /// Removes everything of a job (missing is fine).
    pub async fn remove(&self, id: &str) -> io::Result<()> {
        if let Some(root) = &self.local_root {
            return match tokio::fs::remove_dir_all(root.join(job_prefix(id))).await {
                Err(e) if e.kind() != io::ErrorKind::NotFound => Err(e),
                _ => Ok(()),
            };
        }
        self.remove_prefix(&job_prefix(id)).await
    }

    /// Deletes every object under `prefix` (a remote store).
    async fn remove_prefix(&self, prefix: &str) -> io::Result<()> {
        let prefix = ObjectPath::from(prefix);
        let keys = self.objects.list(Some(&prefix)).map_ok(|meta| meta.location).boxed();
        self.objects.delete_stream(keys).try_collect::<Vec<_>>().await.map_err(object_error)?;
        Ok(())
    }

    /// Ids of every job that has files (to find files whose row is gone).
    pub async fn job_ids(&self) -> io::Result<Vec<String>> {
        let listing = self.objects.list_with_delimiter(Some(&ObjectPath::from("jobs"))).await.map_err(object_error)?;
        Ok(listing.common_prefixes.iter().filter_map(|p| p.filename().map(str::to_owned)).collect())
    }
}

fn sync_dir(dir: &Path) -> io::Result<()> {
    std::fs::File::open(dir)?.sync_all()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn store_urls_parse() {
        assert_eq!("s3://b/p/q/".parse::<StoreUrl>(), Ok(StoreUrl::S3 { bucket: "b".into(), prefix: "p/q".into() }));
        assert_eq!("s3://b".parse::<StoreUrl>(), Ok(StoreUrl::S3 { bucket: "b".into(), prefix: String::new() }));
        assert_eq!("file:///var/x".parse::<StoreUrl>(), Ok(StoreUrl::Local("/var/x".into())));
        assert_eq!("data".parse::<StoreUrl>(), Ok(StoreUrl::Local("data".into())));
        assert!("s3://".parse::<StoreUrl>().is_err());
        assert!("gs://b/p".parse::<StoreUrl>().is_err());
    }

    #[tokio::test]
    async fn local_store_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let store = ArtifactStore::open(&StoreUrl::Local(dir.path().to_owned()), dir.path()).unwrap();
        let staged = store.staging_path();
        std::fs::write(&staged, b"cloud").unwrap();
        store.commit_input(&staged, "j1", Some(b"field".to_vec())).await.unwrap();
        assert!(!staged.exists());
        assert_eq!(store.init_field("j1").await.unwrap().as_deref(), Some(&b"field"[..]));
        let workspace = store.workspace("j1", 2).await.unwrap();
        assert_eq!(std::fs::read(&workspace.input).unwrap(), b"cloud");
        std::fs::create_dir_all(&workspace.results).unwrap();
        std::fs::write(workspace.results.join("summary.json"), b"{}").unwrap();
        store.publish(&workspace).await.unwrap();
        let opened = store.open_result("j1", Some(&workspace.prefix), "summary.json").await.unwrap().unwrap();
        assert_eq!(opened.size, 2);
        assert!(store.open_result("j1", Some(&workspace.prefix), "mesh.ply").await.unwrap().is_none());
        assert!(store.open_result("j1", None, "summary.json").await.unwrap().is_none(), "legacy prefix is another place");
        assert_eq!(store.job_ids().await.unwrap(), ["j1"]);
        store.remove("j1").await.unwrap();
        assert!(store.job_ids().await.unwrap().is_empty());
    }
}
