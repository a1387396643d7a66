//! The artifact store: uploads and results under the data directory, one folder per job
//! (`jobs/<id>/input`, `jobs/<id>/init.safetensors` for a job that starts from another's
//! field, `jobs/<id>/results/<name>`), plus `staging/` for uploads that are
//! still being received or checked. Everything that becomes visible is fsynced and renamed
//! into place; an S3-compatible store would implement the same few methods.

use std::io;
use std::path::{Path, PathBuf};

/// Result files a client may download.
pub const RESULT_FILES: [&str; 6] = ["normals.ply", "denoised.ply", "mesh.ply", "mesh.obj", "field.safetensors", "summary.json"];

/// Files of jobs under one directory.
#[derive(Debug, Clone)]
pub struct ArtifactStore {
    root: PathBuf,
}

impl ArtifactStore {
    /// Uses (and creates) `jobs/` and `staging/` under `data_dir`; clears stale staging files.
    pub fn open(data_dir: &Path) -> io::Result<Self> {
        let store = Self { root: data_dir.to_owned() };
        std::fs::create_dir_all(store.jobs_dir())?;
        let staging = store.staging_dir();
        if staging.exists() {
            std::fs::remove_dir_all(&staging)?;
        }
        std::fs::create_dir_all(staging)?;
        Ok(store)
    }

    fn jobs_dir(&self) -> PathBuf {
        self.root.join("jobs")
    }

    fn staging_dir(&self) -> PathBuf {
        self.root.join("staging")
    }

    /// A fresh path in the staging area for an upload in flight.
    pub fn staging_path(&self) -> PathBuf {
        self.staging_dir().join(format!("{}.upload", uuid::Uuid::new_v4()))
    }

    /// The folder of one job.
    pub fn job_dir(&self, id: &str) -> PathBuf {
        self.jobs_dir().join(id)
    }

    /// The stored upload of a job.
    pub fn input_path(&self, id: &str) -> PathBuf {
        self.job_dir(id).join("input")
    }

    /// The field a job starts from (copied from the `init_from` job when it was accepted).
    pub fn init_path(&self, id: &str) -> PathBuf {
        self.job_dir(id).join("init.safetensors")
    }

    /// The folder `write_artifacts` writes a job's results into.
    pub fn results_dir(&self, id: &str) -> PathBuf {
        self.job_dir(id).join("results")
    }

    /// The path of result `name`, if `name` is a downloadable result file.
    pub fn result_path(&self, id: &str, name: &str) -> Option<PathBuf> {
        RESULT_FILES.contains(&name).then(|| self.results_dir(id).join(name))
    }

    /// Moves a checked, fsynced upload into its job folder, with the field the job starts
    /// from when it has one, and makes both durable.
    pub fn commit_input(&self, staged: &Path, id: &str, init: Option<&[u8]>) -> io::Result<()> {
        let dir = self.job_dir(id);
        std::fs::create_dir_all(&dir)?;
        if let Some(bytes) = init {
            lgsf_io::write_atomically(&self.init_path(id), |w| std::io::Write::write_all(w, bytes))?;
        }
        std::fs::rename(staged, self.input_path(id))?;
        sync_dir(&dir)?;
        sync_dir(&self.jobs_dir())
    }

    /// Removes everything of a job (missing is fine).
    pub fn remove(&self, id: &str) -> io::Result<()> {
        match std::fs::remove_dir_all(self.job_dir(id)) {
            Err(e) if e.kind() != io::ErrorKind::NotFound => Err(e),
            _ => Ok(()),
        }
    }

    /// Ids of every job folder (to find folders whose row is gone).
    pub fn job_ids(&self) -> io::Result<Vec<String>> {
        std::fs::read_dir(self.jobs_dir())?
            .map(|entry| Ok(entry?.file_name().to_string_lossy().into_owned()))
            .collect()
    }
}

fn sync_dir(dir: &Path) -> io::Result<()> {
    std::fs::File::open(dir)?.sync_all()
}
