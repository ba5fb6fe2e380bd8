//! What fnt may read: every read of a rule file, an import, an asset or a buffer inside an
//! asset goes through a [`ReadPolicy`].
//!
//! A rule file is untrusted input, so what it names is confined: only regular files inside
//! the read root (the rule file's folder, or `--root DIR`) or a folder added with
//! `--allow-read DIR`, judged after symlinks are resolved, and no larger than a cap. FIFOs,
//! devices and directories are refused before they are opened for reading, and the file is
//! opened without blocking and read through a size limit, so `/dev/zero`, a FIFO or
//! `/dev/stdin` can neither hang a build nor exhaust memory. docs/security.md states the
//! rule for users.

use std::collections::HashMap;
use std::fmt;
use std::io::Read;
use std::path::{Component, Path, PathBuf};
use std::sync::Mutex;

/// The default cap on one file read: far above any shipped model or asset.
pub const DEFAULT_MAX_READ_BYTES: u64 = 256 << 20;

/// How the read root is chosen (the command line's `--root`, `--allow-read` and
/// `--max-read-bytes`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadOptions {
    /// The read root; `None` for the folder of the rule file.
    pub root: Option<PathBuf>,
    /// More folders that may be read.
    pub allow: Vec<PathBuf>,
    /// Largest file that may be read, in bytes.
    pub max_bytes: u64,
}

impl Default for ReadOptions {
    fn default() -> ReadOptions {
        ReadOptions { root: None, allow: Vec::new(), max_bytes: DEFAULT_MAX_READ_BYTES }
    }
}

impl ReadOptions {
    /// The policy for a compilation whose rule file (or base folder) is in `dir`.
    pub fn policy_for(&self, dir: &Path) -> Result<ReadPolicy, ReadError> {
        let root = self.root.as_deref().unwrap_or(dir);
        let mut policy = ReadPolicy::new(root, self.max_bytes)?;
        for d in &self.allow {
            policy.allow(d)?;
        }
        Ok(policy)
    }
}

/// Folders that may be read and the largest file that may be read. Clone-free: shared by
/// reference (the sources of a compilation hold it in an `Arc`).
#[derive(Debug)]
pub struct ReadPolicy {
    /// Canonical folders; the first is the root that relative names are taken from.
    roots: Vec<PathBuf>,
    max_bytes: u64,
    /// Answers already given, so a million `i("tree.glb")` cost one lookup each.
    checked: Mutex<HashMap<PathBuf, Result<PathBuf, ReadError>>>,
}

/// Why a file may not be read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ReadError {
    /// Nothing at that path (or a dangling symlink).
    NotFound(PathBuf),
    /// The file lies outside every allowed folder, whether or not it exists there.
    Outside {
        /// The path as written, made absolute, with `.` and `..` taken away by spelling
        /// alone: nothing outside the root was looked at to make it.
        shown: PathBuf,
        /// The spelling stays inside the root, but a symbolic link in it leads out.
        via_link: bool,
        /// The read root.
        root: PathBuf,
    },
    /// A directory, FIFO, device or socket.
    NotRegular {
        /// The path that was asked for.
        path: PathBuf,
        /// What it is.
        kind: &'static str,
    },
    /// Larger than the cap.
    TooLarge {
        /// The path that was asked for.
        path: PathBuf,
        /// The cap in bytes.
        max: u64,
    },
    /// Any other failure of the operating system.
    Io {
        /// The path that was asked for.
        path: PathBuf,
        /// The system's message.
        message: String,
    },
}

/// The reason only; callers put the path the user wrote in front of it.
impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReadError::NotFound(_) => write!(f, "there is no such file"),
            ReadError::Outside { root, via_link: true, .. } => {
                write!(f, "a symbolic link on the way leads outside the folder fnt may read (`{}`)", root.display())
            }
            ReadError::Outside { shown, root, .. } => {
                write!(f, "it is `{}`, outside the folder fnt may read (`{}`)", shown.display(), root.display())
            }
            ReadError::NotRegular { kind, .. } => write!(f, "it is {kind}, not a regular file"),
            ReadError::TooLarge { max, .. } => write!(f, "it is larger than the read limit of {max} bytes"),
            ReadError::Io { message, .. } => write!(f, "{message}"),
        }
    }
}

impl ReadError {
    /// What the user can do about it.
    pub fn help(&self) -> Option<&'static str> {
        match self {
            ReadError::Outside { .. } => Some(
                "a rule file may read only inside its own folder; pass `--root DIR` or `--allow-read DIR` to widen it",
            ),
            ReadError::TooLarge { .. } => Some("pass `--max-read-bytes N` to raise the limit"),
            _ => None,
        }
    }
}

impl ReadPolicy {
    /// A policy whose root is `root` (which must exist), reading at most `max_bytes` per file.
    pub fn new(root: &Path, max_bytes: u64) -> Result<ReadPolicy, ReadError> {
        let root = canonical_dir(root)?;
        Ok(ReadPolicy { roots: vec![root], max_bytes, checked: Mutex::new(HashMap::new()) })
    }

    /// Also allows reading inside `dir`.
    pub fn allow(&mut self, dir: &Path) -> Result<(), ReadError> {
        let dir = canonical_dir(dir)?;
        self.roots.push(dir);
        Ok(())
    }

    /// The read root (canonical).
    pub fn root(&self) -> &Path {
        &self.roots[0]
    }

    /// The largest file that may be read.
    pub fn max_bytes(&self) -> u64 {
        self.max_bytes
    }

    /// Resolves `path` (symlinks included) and checks that it is a regular file inside an
    /// allowed folder and under the cap; returns the canonical path.
    pub fn check(&self, path: &Path) -> Result<PathBuf, ReadError> {
        if let Some(answer) = self.checked.lock().unwrap_or_else(|e| e.into_inner()).get(path) {
            return answer.clone();
        }
        let answer = self.check_uncached(path);
        self.checked.lock().unwrap_or_else(|e| e.into_inner()).insert(path.to_path_buf(), answer.clone());
        answer
    }

    /// Whether a resolved path is inside an allowed folder.
    fn allows(&self, resolved: &Path) -> bool {
        self.roots.iter().any(|r| resolved.starts_with(r))
    }

    /// A path outside every allowed folder is refused as outside before anything is said
    /// about its existence: "no such file" for a missing file and "outside" for a present
    /// one would let a rule file probe which files exist outside its root. The answer and
    /// its message depend only on the spelling and on what lies inside the root.
    fn check_uncached(&self, path: &Path) -> Result<PathBuf, ReadError> {
        let canonical = match std::fs::canonicalize(path) {
            Ok(c) => c,
            Err(e) => {
                if !self.allows(&resolve_best_effort(path)) {
                    return Err(self.outside(path));
                }
                return Err(match e.kind() {
                    std::io::ErrorKind::NotFound => ReadError::NotFound(path.to_path_buf()),
                    _ => ReadError::Io { path: path.to_path_buf(), message: e.to_string() },
                });
            }
        };
        if !self.allows(&canonical) {
            return Err(self.outside(path));
        }
        let meta = std::fs::metadata(&canonical)
            .map_err(|e| ReadError::Io { path: path.to_path_buf(), message: e.to_string() })?;
        regular(path, &meta)?;
        if meta.len() > self.max_bytes {
            return Err(ReadError::TooLarge { path: path.to_path_buf(), max: self.max_bytes });
        }
        Ok(canonical)
    }

    fn outside(&self, path: &Path) -> ReadError {
        let shown = lexical(path);
        ReadError::Outside { via_link: self.allows(&shown), shown, root: self.root().to_path_buf() }
    }

    /// Reads a whole file after [`ReadPolicy::check`]; returns its canonical path and bytes.
    pub fn read(&self, path: &Path) -> Result<(PathBuf, Vec<u8>), ReadError> {
        let canonical = self.check(path)?;
        let bytes = read_capped(&canonical, self.max_bytes).map_err(|e| match e {
            ReadError::NotRegular { kind, .. } => ReadError::NotRegular { path: path.to_path_buf(), kind },
            ReadError::TooLarge { max, .. } => ReadError::TooLarge { path: path.to_path_buf(), max },
            other => other,
        })?;
        Ok((canonical, bytes))
    }

    /// `canonical` relative to the root that contains it, with `/` between the parts: how
    /// the output names a source file, whatever the command line's spelling.
    pub fn relative_name(&self, canonical: &Path) -> String {
        let rel = self.roots.iter().find_map(|r| canonical.strip_prefix(r).ok()).unwrap_or(canonical);
        let parts: Vec<String> = rel
            .components()
            .filter_map(|c| match c {
                Component::Normal(s) => Some(s.to_string_lossy().into_owned()),
                _ => None,
            })
            .collect();
        parts.join("/")
    }
}

fn absolute(path: &Path) -> PathBuf {
    if path.is_absolute() {
        return path.to_path_buf();
    }
    std::env::current_dir().map(|d| d.join(path)).unwrap_or_else(|_| path.to_path_buf())
}

/// `path` made absolute, with `.` and `..` applied to the spelling alone (no file is
/// looked at).
fn lexical(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in absolute(path).components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            other => out.push(other.as_os_str()),
        }
    }
    out
}

/// Where `path` leads when some part of it is missing (or is not a folder): symbolic links
/// are followed as the system would, as far as they exist, and the rest is applied to the
/// spelling. For a path that exists this is its canonical form.
fn resolve_best_effort(path: &Path) -> PathBuf {
    use std::ffi::OsString;
    enum Step {
        Root(OsString),
        Up,
        Name(OsString),
    }
    fn steps(p: &Path) -> impl DoubleEndedIterator<Item = Step> + '_ {
        p.components().filter_map(|c| match c {
            Component::Prefix(_) | Component::RootDir => Some(Step::Root(c.as_os_str().to_owned())),
            Component::CurDir => None,
            Component::ParentDir => Some(Step::Up),
            Component::Normal(n) => Some(Step::Name(n.to_owned())),
        })
    }
    // The system's own limit on links in one lookup (Linux's MAXSYMLINKS).
    const MAX_LINKS: u32 = 40;
    let abs = absolute(path);
    let mut todo: Vec<Step> = steps(&abs).rev().collect();
    let mut cur = PathBuf::new();
    let (mut links, mut missing) = (0, false);
    while let Some(step) = todo.pop() {
        match step {
            // Pushing a root or a prefix replaces what is there.
            Step::Root(r) => cur.push(r),
            Step::Up => {
                cur.pop();
            }
            Step::Name(n) => {
                let next = cur.join(&n);
                if !missing {
                    match std::fs::symlink_metadata(&next) {
                        Ok(m) if m.file_type().is_symlink() && links < MAX_LINKS => {
                            links += 1;
                            if let Ok(target) = std::fs::read_link(&next) {
                                todo.extend(steps(&target).rev().collect::<Vec<_>>());
                                continue;
                            }
                            missing = true;
                        }
                        Ok(m) => missing = m.file_type().is_symlink() || (!m.is_dir() && !todo.is_empty()),
                        Err(_) => missing = true,
                    }
                }
                cur = next;
            }
        }
    }
    cur
}

fn canonical_dir(dir: &Path) -> Result<PathBuf, ReadError> {
    let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
    let canonical = std::fs::canonicalize(dir).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => ReadError::NotFound(dir.to_path_buf()),
        _ => ReadError::Io { path: dir.to_path_buf(), message: e.to_string() },
    })?;
    if !canonical.is_dir() {
        return Err(ReadError::Io { path: dir.to_path_buf(), message: "it is not a folder".into() });
    }
    Ok(canonical)
}

/// How many folders deep a walk goes below the folder it was given.
pub const MAX_WALK_DEPTH: usize = 64;

/// What [`walk_files`] found below a folder.
#[derive(Debug, Default)]
pub struct Walk {
    /// Regular files with the extension, each real file once, sorted.
    pub files: Vec<PathBuf>,
    /// Symbolic links with the extension that lead to a regular file not already in
    /// `files`, sorted: readers may follow them, writers leave them alone.
    pub links: Vec<PathBuf>,
    /// What was not entered, and why (for a note to the user), in the order met.
    pub skipped: Vec<(PathBuf, &'static str)>,
}

impl Walk {
    /// The files a command that only reads may take: `files` and `links`, sorted.
    pub fn readable(mut self) -> Vec<PathBuf> {
        self.files.append(&mut self.links);
        self.files.sort();
        self.files
    }
}

/// The files below `path` whose extension is `ext` (or `path` itself when it is a file),
/// for every command that takes a folder. Each real folder is entered once (a set of
/// canonical paths), at most [`MAX_WALK_DEPTH`] deep, and symbolic links to folders are
/// never followed: a folder they lead to inside `path` is walked where it lies, and one
/// outside is left out, named in `skipped`. So a link to `.` cannot loop and a walk never
/// leaves the folder it was given. Unreadable folders are skipped.
pub fn walk_files(path: &Path, ext: &str) -> Walk {
    let mut walk = Walk::default();
    if path.is_file() {
        walk.files.push(path.to_path_buf());
        return walk;
    }
    let Ok(root) = std::fs::canonicalize(path) else { return walk };
    let mut seen_dirs = std::collections::HashSet::new();
    let mut seen_files = std::collections::HashSet::new();
    let mut links = Vec::new();
    let mut stack = vec![(path.to_path_buf(), 0usize)];
    while let Some((dir, depth)) = stack.pop() {
        if !std::fs::canonicalize(&dir).is_ok_and(|c| seen_dirs.insert(c)) {
            continue;
        }
        let Ok(rd) = std::fs::read_dir(&dir) else { continue };
        let mut entries: Vec<(PathBuf, std::fs::FileType)> =
            rd.filter_map(|e| e.ok().and_then(|e| Some((e.path(), e.file_type().ok()?)))).collect();
        entries.sort_by(|a, b| b.0.cmp(&a.0)); // popped in name order
        for (p, ft) in entries {
            let wanted = p.extension().is_some_and(|e| e == ext);
            if ft.is_dir() {
                if depth + 1 > MAX_WALK_DEPTH {
                    walk.skipped.push((p, "deeper than the walk goes (64 folders)"));
                } else {
                    stack.push((p, depth + 1));
                }
            } else if ft.is_file() && wanted {
                if std::fs::canonicalize(&p).is_ok_and(|c| seen_files.insert(c)) {
                    walk.files.push(p);
                }
            } else if ft.is_symlink() {
                let target = std::fs::canonicalize(&p);
                match target {
                    Ok(t) if t.is_dir() && !t.starts_with(&root) => {
                        walk.skipped.push((p, "a symbolic link to a folder outside; not followed"))
                    }
                    Ok(t) if t.is_file() && wanted => links.push((p, t)),
                    _ => {}
                }
            }
        }
    }
    walk.files.sort();
    links.retain(|(_, t)| seen_files.insert(t.clone()));
    walk.links = links.into_iter().map(|(p, _)| p).collect();
    walk.links.sort();
    walk
}

/// Replaces the file at `path` with `bytes` atomically: a temporary sibling is written,
/// given the file's permissions before any byte goes in (a 0600 file stays 0600, its new
/// text never world-readable even for a moment), synced, and renamed over the file. A
/// symbolic link at `path` is not replaced: the file it leads to is.
pub fn replace_file(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let target = if std::fs::symlink_metadata(path)?.file_type().is_symlink() {
        std::fs::canonicalize(path)?
    } else {
        path.to_path_buf()
    };
    let perms = std::fs::metadata(&target)?.permissions();
    let dir = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    // A prefix of the name, so that a 250-byte name still leaves room for the rest.
    let name: String = target.file_name().map(|n| n.to_string_lossy().chars().take(64).collect()).unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let temp = dir.join(format!(".{name}.{}-{n}.tmp", std::process::id()));
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
        options.mode(perms.mode() & 0o777);
    }
    let result = (|| {
        let mut f = options.open(&temp)?;
        // The mode given at creation is narrowed by the umask; set it exactly.
        f.set_permissions(perms)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&temp, &target)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&temp);
    }
    result
}

fn regular(path: &Path, meta: &std::fs::Metadata) -> Result<(), ReadError> {
    let ft = meta.file_type();
    if ft.is_file() {
        return Ok(());
    }
    let kind = if ft.is_dir() {
        "a directory"
    } else {
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileTypeExt;
            if ft.is_fifo() {
                "a FIFO"
            } else if ft.is_char_device() || ft.is_block_device() {
                "a device"
            } else if ft.is_socket() {
                "a socket"
            } else {
                "a special file"
            }
        }
        #[cfg(not(unix))]
        {
            "a special file"
        }
    };
    Err(ReadError::NotRegular { path: path.to_path_buf(), kind })
}

/// Reads a regular file of at most `max` bytes, whatever `path` is: the file is opened
/// without blocking (a FIFO swapped in after a check cannot stall the open), checked again
/// through the open handle, and read through a limit of one byte more than the cap, so a
/// file that grows, or a `/proc` file whose size reads as 0, is still bounded.
pub fn read_capped(path: &Path, max: u64) -> Result<Vec<u8>, ReadError> {
    let io = |e: std::io::Error| ReadError::Io { path: path.to_path_buf(), message: e.to_string() };
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK);
    }
    let file = options.open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    regular(path, &meta)?;
    if meta.len() > max {
        return Err(ReadError::TooLarge { path: path.to_path_buf(), max });
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(max.saturating_add(1)).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > max {
        return Err(ReadError::TooLarge { path: path.to_path_buf(), max });
    }
    Ok(bytes)
}

/// The path an asset named `name` in a rule file stands for, checked against the
/// compilation's read policy (or, for sources built without one, confined to `base_dir`).
pub fn asset_path(policy: Option<&ReadPolicy>, base_dir: &Path, name: &str) -> Result<PathBuf, ReadError> {
    let joined = base_dir.join(name);
    match policy {
        Some(policy) => policy.check(&joined),
        None => ReadPolicy::new(base_dir, DEFAULT_MAX_READ_BYTES)?.check(&joined),
    }
}

/// A size as the command line takes it: a number of bytes, or one with a binary unit
/// (`1500K`, `512M`, `2G`, `1T`; K = 1024 bytes, a trailing `B` or `iB` allowed). Zero and
/// sizes past the address space are refused.
pub fn parse_bytes(s: &str) -> Result<usize, String> {
    let t = s.trim();
    let (num, unit) = t.split_at(t.find(|c: char| !c.is_ascii_digit()).unwrap_or(t.len()));
    let shift = match unit.trim().to_ascii_uppercase().trim_end_matches("IB").trim_end_matches('B') {
        "" => 0,
        "K" => 10,
        "M" => 20,
        "G" => 30,
        "T" => 40,
        _ => return Err(format!("`{s}` is not a size: write a number of bytes, or one with K, M or G")),
    };
    let n: usize = num.parse().map_err(|_| format!("`{s}` is not a size: write a number such as 512M or 1G"))?;
    n.checked_mul(1usize << shift).filter(|&b| b > 0).ok_or_else(|| format!("`{s}` is not a usable size"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_take_binary_units_and_refuse_nonsense() {
        assert_eq!(parse_bytes("1500"), Ok(1500));
        assert_eq!(parse_bytes("1500K"), Ok(1500 << 10));
        assert_eq!(parse_bytes("512MiB"), Ok(512 << 20));
        assert_eq!(parse_bytes(" 2g "), Ok(2 << 30));
        for bad in ["", "0", "1X", "-1G", "G", "99999999999999999999T"] {
            assert!(parse_bytes(bad).is_err(), "{bad:?} is refused");
        }
    }

    fn temp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("fnt-fs-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn confines_to_the_root_after_resolving_symlinks() {
        let d = temp("confine");
        std::fs::create_dir_all(d.join("root/sub")).unwrap();
        std::fs::write(d.join("root/sub/a.fnt"), "x").unwrap();
        std::fs::write(d.join("secret.txt"), "s").unwrap();
        let p = ReadPolicy::new(&d.join("root"), 100).unwrap();
        assert!(p.read(&d.join("root/sub/../sub/a.fnt")).is_ok());
        assert_eq!(p.relative_name(&p.check(&d.join("root/sub/a.fnt")).unwrap()), "sub/a.fnt");
        assert!(matches!(p.check(&d.join("root/../secret.txt")), Err(ReadError::Outside { .. })));
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(d.join("secret.txt"), d.join("root/link.fnt")).unwrap();
            assert!(matches!(p.check(&d.join("root/link.fnt")), Err(ReadError::Outside { .. })));
            assert!(matches!(p.check(Path::new("/etc/passwd")), Err(ReadError::Outside { .. })));
        }
        assert!(matches!(p.check(&d.join("root/nope")), Err(ReadError::NotFound(_))));
        // Outside the root, a missing file is refused as outside, like a present one.
        for missing in ["root/../nope", "nope/x", "secret.txt/x", "root/nope/../../nope"] {
            let e = p.check(&d.join(missing)).unwrap_err();
            assert!(matches!(e, ReadError::Outside { via_link: false, .. }), "{missing}: {e:?}");
        }
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(d.join("gone"), d.join("root/dangling.fnt")).unwrap();
            let e = p.check(&d.join("root/dangling.fnt")).unwrap_err();
            assert!(matches!(e, ReadError::Outside { via_link: true, .. }), "{e:?}");
            std::os::unix::fs::symlink("sub", d.join("root/in")).unwrap();
            assert!(matches!(p.check(&d.join("root/in/nope")), Err(ReadError::NotFound(_))));
        }
        assert!(matches!(p.check(&d.join("root/sub")), Err(ReadError::NotRegular { kind: "a directory", .. })));
        std::fs::write(d.join("root/big"), [0u8; 101]).unwrap();
        assert!(matches!(p.read(&d.join("root/big")), Err(ReadError::TooLarge { max: 100, .. })));
        let mut wide = ReadPolicy::new(&d.join("root"), 100).unwrap();
        wide.allow(&d).unwrap();
        assert!(wide.read(&d.join("secret.txt")).is_ok());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn devices_are_not_read() {
        for dev in ["/dev/zero", "/dev/urandom", "/dev/null"] {
            assert!(matches!(read_capped(Path::new(dev), 1 << 20), Err(ReadError::NotRegular { .. })), "{dev}");
        }
    }
}
