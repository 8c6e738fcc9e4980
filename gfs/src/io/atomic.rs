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

/// Writes a set of files into `dir` together: `write` puts the files `names` (plain file
/// names) into a temporary directory inside `dir` (its argument), and they replace those of
/// `dir` only when `write` succeeded for all of them. On any error `dir` is left as it was:
/// files of an earlier set that were already replaced are put back, and directories this
/// call created are removed again. (A crash partway through the moves can still leave a
/// mixed set; the moves are renames within one directory, so that window is short.)
pub fn write_together(dir: &Path, names: &[&str], write: impl FnOnce(&Path) -> Result<(), IoError>) -> Result<(), IoError> {
    // The directories create_dir_all will make, deepest first, to remove on failure.
    let created: Vec<&Path> = dir.ancestors().take_while(|d| !d.as_os_str().is_empty() && !d.exists()).collect();
    std::fs::create_dir_all(dir).map_err(write_error(dir))?;
    let result = stage_and_replace(dir, names, write);
    if result.is_err() {
        for d in &created {
            // remove_dir only removes an empty directory: nothing else is ever lost.
            let _ = std::fs::remove_dir(d);
        }
    }
    result
}

/// The error of an I/O failure writing or moving `path`.
fn write_error(path: &Path) -> impl FnOnce(std::io::Error) -> IoError + '_ {
    move |source| IoError::Write { path: path.to_owned(), source }
}

/// [`write_together`] once `dir` exists.
fn stage_and_replace(dir: &Path, names: &[&str], write: impl FnOnce(&Path) -> Result<(), IoError>) -> Result<(), IoError> {
    if let Some(name) = names.iter().find(|n| Path::new(n).file_name() != Some(std::ffi::OsStr::new(n))) {
        return Err(IoError::format(dir.join(name), "a file of a set must be a plain file name"));
    }
    if let Some(name) = names.iter().find(|n| dir.join(n).is_dir()) {
        return Err(IoError::format(dir.join(name), "is a directory; it would be replaced by a file"));
    }
    let staging = tempfile::Builder::new().prefix(".staging-").tempdir_in(dir).map_err(write_error(dir))?;
    write(staging.path())?;
    let previous = staging.path().join(".previous");
    std::fs::create_dir(&previous).map_err(write_error(&previous))?;
    // The earlier set's files go aside first, then the new ones in; an error undoes the
    // moves made so far.
    let (mut set_aside, mut moved_in) = (Vec::new(), Vec::new());
    let mut moves = || -> Result<(), IoError> {
        for name in names {
            let target = dir.join(name);
            if target.symlink_metadata().is_ok() {
                std::fs::rename(&target, previous.join(name)).map_err(write_error(&target))?;
                set_aside.push(*name);
            }
        }
        for name in names {
            let target = dir.join(name);
            std::fs::rename(staging.path().join(name), &target).map_err(write_error(&target))?;
            moved_in.push(*name);
        }
        Ok(())
    };
    let result = moves();
    if result.is_err() {
        for name in moved_in {
            let _ = std::fs::remove_file(dir.join(name));
        }
        for name in set_aside {
            let _ = std::fs::rename(previous.join(name), dir.join(name));
        }
    }
    result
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
        assert!(!out.exists(), "nothing of the set is left, nor the directory made for it");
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
    fn a_failed_set_puts_the_earlier_set_back_and_removes_the_directories_it_made() {
        let root = tempfile::tempdir().expect("tempdir");
        let out = root.path().join("run").join("check");
        let write = |a: &'static str, b: Option<&'static str>| {
            move |staging: &Path| {
                write_atomic(&staging.join("a.txt"), |w| w.write_all(a.as_bytes()))?;
                b.map_or(Ok(()), |b| write_atomic(&staging.join("b.txt"), |w| w.write_all(b.as_bytes())))
            }
        };
        // A first write into a new nested directory that fails leaves no directory.
        let names = ["a.txt", "b.txt"];
        write_together(&out, &names, |_| Err(IoError::format(out.join("a.txt"), "simulated failure"))).expect_err("fails");
        assert_eq!(std::fs::read_dir(root.path()).expect("list").count(), 0, "run/check removed again");
        write_together(&out, &names, write("old a", Some("old b"))).expect("the first set");
        // The writer forgets b.txt: a.txt was already replaced when b.txt's move fails.
        let err = write_together(&out, &names, write("new a", None)).expect_err("b.txt is missing");
        assert!(err.to_string().contains("b.txt"), "{err}");
        let read = |name: &str| std::fs::read_to_string(out.join(name)).expect("read");
        assert_eq!((read("a.txt").as_str(), read("b.txt").as_str()), ("old a", "old b"), "the earlier set is back");
        assert_eq!(std::fs::read_dir(&out).expect("list").count(), 2, "no staging left");
        // A directory where a file of the set goes is refused before anything moves.
        std::fs::create_dir(out.join("c.txt")).expect("mkdir");
        let err = write_together(&out, &["a.txt", "c.txt"], write("new a", None)).expect_err("c.txt is a directory");
        assert!(err.to_string().contains("c.txt") && err.to_string().contains("directory"), "{err}");
        assert_eq!(read("a.txt"), "old a");
        write_together(&out, &names, write("new a", Some("new b"))).expect("the second set");
        assert_eq!((read("a.txt").as_str(), read("b.txt").as_str()), ("new a", "new b"));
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
