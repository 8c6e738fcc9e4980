//! Write-to-temporary-then-rename, so readers never see a partial file.

use std::io::{BufWriter, Write};
use std::path::Path;

use super::IoError;

/// Writes `path` through `write`: the content goes to a temporary file in the same
/// directory, which is renamed over `path` only when `write` succeeded and the data is
/// flushed. On any error the temporary file is removed and `path` is left untouched.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<&mut std::fs::File>) -> std::io::Result<()>,
) -> Result<(), IoError> {
    let wrap = |source| IoError::Write {
        path: path.to_owned(),
        source,
    };
    let dir = match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(".tmp-")
        .tempfile_in(dir)
        .map_err(wrap)?;
    {
        let mut writer = BufWriter::new(tmp.as_file_mut());
        write(&mut writer).map_err(wrap)?;
        writer.flush().map_err(wrap)?;
    }
    tmp.as_file().sync_all().map_err(wrap)?;
    // Temporary files are private (0600); the output is an ordinary file.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file().set_permissions(std::fs::Permissions::from_mode(0o644)).map_err(wrap)?;
    }
    tmp.persist(path).map_err(|e| wrap(e.error))?;
    Ok(())
}

/// Writes a set of files into `dir` together: `write` puts the files `names` into a
/// temporary directory inside `dir` (its argument), and they are moved into `dir` only when
/// `write` succeeded for all of them. On an error nothing of the set is left in `dir` (a
/// failed rename partway leaves the files moved so far, each whole).
pub fn write_together(dir: &Path, names: &[&str], write: impl FnOnce(&Path) -> Result<(), IoError>) -> Result<(), IoError> {
    std::fs::create_dir_all(dir).map_err(|source| IoError::Write { path: dir.to_owned(), source })?;
    let staging = tempfile::Builder::new()
        .prefix(".staging-")
        .tempdir_in(dir)
        .map_err(|source| IoError::Write { path: dir.to_owned(), source })?;
    write(staging.path())?;
    for name in names {
        std::fs::rename(staging.path().join(name), dir.join(name))
            .map_err(|source| IoError::Write { path: dir.join(name), source })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_set_of_files_appears_whole_or_not_at_all() {
        let dir = tempfile::tempdir().expect("tempdir");
        let out = dir.path().join("check");
        let err = write_together(&out, &["a.txt", "b.txt"], |staging| {
            write_atomic(&staging.join("a.txt"), |w| w.write_all(b"a"))?;
            Err(IoError::format(staging.join("b.txt"), "simulated failure"))
        })
        .expect_err("the second file fails");
        assert!(err.to_string().contains("b.txt"), "{err}");
        assert_eq!(std::fs::read_dir(&out).expect("list").count(), 0, "nothing of the set is left");
        write_together(&out, &["a.txt", "b.txt"], |staging| {
            write_atomic(&staging.join("a.txt"), |w| w.write_all(b"a"))?;
            write_atomic(&staging.join("b.txt"), |w| w.write_all(b"b"))
        })
        .expect("both files written");
        let mut names: Vec<_> = std::fs::read_dir(&out).expect("list").map(|e| e.expect("entry").file_name()).collect();
        names.sort();
        assert_eq!(names, ["a.txt", "b.txt"]);
    }

    #[test]
    fn failed_write_leaves_nothing_behind() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("out.bin");
        let err = write_atomic(&path, |w| {
            w.write_all(b"partial")?;
            Err(std::io::Error::other("simulated failure"))
        })
        .expect_err("write fails");
        assert!(err.to_string().contains("out.bin"));
        assert_eq!(std::fs::read_dir(dir.path()).expect("list").count(), 0);
        write_atomic(&path, |w| w.write_all(b"whole")).expect("write succeeds");
        assert_eq!(std::fs::read(&path).expect("read"), b"whole");
    }
}
