//! Recovering the frames of a recording whose writer was killed.
//!
//! A killed run leaves its files unfinished ([`super::files`]: `NAME.EXT.<pid>.partial`):
//! an `.rrd` without its footer, which `rerun rrd verify` rejects, and an
//! MCAP file without its summary section, which seeking readers cannot open.
//! Both formats are streams of self-delimited records, so everything up to
//! the last complete record is intact. [`recover`] reads the file from the
//! start as a stream, stops at the first incomplete or damaged record, and
//! writes what it read into a new, finished file (for MCAP: chunked and
//! indexed like [`super::mcap_sink`]; for rerun: with the footer). The MCAP
//! sink closes a chunk after every frame, so a killed MCAP recording keeps
//! every frame it finished; the rerun SDK writes on a thread of its own and
//! keeps what it had flushed.

use std::path::{Path, PathBuf};

use super::RecordError;

/// The format of a recording file, from its first bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RecordingFormat {
    /// rerun `.rrd`.
    Rrd,
    /// MCAP.
    Mcap,
}

/// What [`recover`] read and wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct Recovered {
    /// The input's format.
    pub format: RecordingFormat,
    /// Messages copied (rerun log messages, or MCAP messages).
    pub messages: u64,
    /// Bytes of the input.
    pub input_bytes: u64,
    /// Why reading stopped before the end of the input (`None`: the input ended cleanly).
    pub stopped: Option<String>,
    /// The file written.
    pub output: PathBuf,
}

const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// The format of the file at `path`, from its magic bytes.
pub fn format_of(path: &Path) -> Result<RecordingFormat, RecordError> {
    use std::io::Read;
    let mut head = [0u8; 8];
    let n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .map_err(|source| RecordError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    let head = &head[..n];
    if head.starts_with(MCAP_MAGIC) {
        Ok(RecordingFormat::Mcap)
    } else if head.starts_with(b"RRF") {
        Ok(RecordingFormat::Rrd)
    } else {
        Err(RecordError::Encode {
            what: path.display().to_string(),
            message: "neither a rerun .rrd (magic RRF) nor an MCAP file (magic \\x89MCAP0)".into(),
        })
    }
}

/// The default output for recovering `input`: `NAME.recovered.EXT` beside
/// it, where `input` is `NAME.EXT` or a partial file `NAME.EXT.<pid>.partial`.
pub fn default_output(input: &Path) -> PathBuf {
    let name = input
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut base = name.as_str();
    if let Some(stripped) = base.strip_suffix(".partial") {
        base = stripped;
        if let Some((head, pid)) = base.rsplit_once('.')
            && pid.bytes().all(|b| b.is_ascii_digit())
        {
            base = head;
        }
    }
    let recovered = match base.rsplit_once('.') {
        Some((stem, ext)) => format!("{stem}.recovered.{ext}"),
        None => format!("{base}.recovered"),
    };
    input.with_file_name(recovered)
}

/// Copies every complete record of the recording at `input` into a new,
/// finished file at `output`. `output` must not exist (nothing is
/// overwritten); it is written under a temporary name and renamed when done.
pub fn recover(input: &Path, output: &Path) -> Result<Recovered, RecordError> {
    if output.exists() {
        return Err(RecordError::Io {
            path: output.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::AlreadyExists, "exists; choose another output"),
        });
    }
    let format = format_of(input)?;
    let io_in = |source| RecordError::Io {
        path: input.to_path_buf(),
        source,
    };
    let bytes = std::fs::read(input).map_err(io_in)?;
    let partial = output.with_file_name(format!(
        "{}.{}.partial",
        output
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        std::process::id()
    ));
    let result = match format {
        RecordingFormat::Mcap => recover_mcap(&bytes, &partial),
        RecordingFormat::Rrd => recover_rrd(&bytes, &partial),
    };
    let (messages, stopped) = match result {
        Ok(r) => r,
        Err(e) => {
            let _ = std::fs::remove_file(&partial);
            return Err(e);
        }
    };
    std::fs::rename(&partial, output).map_err(|source| RecordError::Io {
        path: output.to_path_buf(),
        source,
    })?;
    Ok(Recovered {
        format,
        messages,
        input_bytes: bytes.len() as u64,
        stopped,
        output: output.to_path_buf(),
    })
}

#[cfg(feature = "mcap")]
fn recover_mcap(bytes: &[u8], out: &Path) -> Result<(u64, Option<String>), RecordError> {
    use mcap::read::{ChunkFlattener, MessageStream, Options};
    use mcap::records::Record;
    let options = Options::IgnoreEndMagic.into();
    let file = std::fs::File::create(out).map_err(|source| RecordError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let mut writer = mcap::WriteOptions::new()
        .profile("")
        .library(format!("handsim {} (recovered)", env!("CARGO_PKG_VERSION")))
        .chunk_size(Some(super::mcap_sink::CHUNK_SIZE))
        .compression_level(super::mcap_sink::ZSTD_LEVEL)
        .create(std::io::BufWriter::new(file))?;
    let mut stopped = None;
    // metadata records (the model's) first, as the sink writes them
    for record in ChunkFlattener::new_with_options(bytes, options)? {
        match record {
            Ok(Record::Metadata(m)) => writer.write_metadata(&m)?,
            Ok(Record::DataEnd(_)) => break,
            Ok(_) => {}
            Err(e) => {
                stopped = Some(e.to_string());
                break;
            }
        }
    }
    let mut messages = 0;
    for message in MessageStream::new_with_options(bytes, options)? {
        match message {
            Ok(m) => {
                writer.write(&m)?;
                messages += 1;
            }
            Err(e) => {
                stopped = Some(e.to_string());
                break;
            }
        }
    }
    writer.finish()?;
    let mut inner = writer.into_inner();
    std::io::Write::flush(&mut inner).map_err(|source| RecordError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    inner.get_ref().sync_all().map_err(|source| RecordError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    Ok((messages, stopped))
}

#[cfg(not(feature = "mcap"))]
fn recover_mcap(_: &[u8], out: &Path) -> Result<(u64, Option<String>), RecordError> {
    Err(RecordError::FeatureDisabled {
        what: out.display().to_string(),
        feature: "mcap",
    })
}

#[cfg(feature = "rerun")]
fn recover_rrd(bytes: &[u8], out: &Path) -> Result<(u64, Option<String>), RecordError> {
    use rerun::external::re_log_encoding::rrd::{DecoderApp, Encoder};
    let encode = |e: &dyn std::fmt::Display| RecordError::Encode {
        what: out.display().to_string(),
        message: e.to_string(),
    };
    let mut encoder = Encoder::local().map_err(|e| encode(&e))?;
    let mut stopped = None;
    let mut messages = 0;
    for message in DecoderApp::decode_lazy(bytes) {
        match message {
            Ok(m) => {
                encoder.append(&m).map_err(|e| encode(&e))?;
                messages += 1;
            }
            Err(e) => {
                stopped = Some(e.to_string());
                break;
            }
        }
    }
    encoder.finish().map_err(|e| encode(&e))?;
    let data = encoder.into_inner().map_err(|e| encode(&e))?;
    let io = |source| RecordError::Io {
        path: out.to_path_buf(),
        source,
    };
    std::fs::write(out, data).map_err(io)?;
    std::fs::File::open(out).and_then(|f| f.sync_all()).map_err(io)?;
    Ok((messages, stopped))
}

#[cfg(not(feature = "rerun"))]
fn recover_rrd(_: &[u8], out: &Path) -> Result<(u64, Option<String>), RecordError> {
    Err(RecordError::FeatureDisabled {
        what: out.display().to_string(),
        feature: "rerun",
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_output_strips_the_partial_suffix() {
        let p = |s: &str| default_output(Path::new(s));
        assert_eq!(p("out/demo.rrd.4242.partial"), Path::new("out/demo.recovered.rrd"));
        assert_eq!(p("out/demo.mcap"), Path::new("out/demo.recovered.mcap"));
        assert_eq!(p("demo.mcap.partial"), Path::new("demo.recovered.mcap"));
        assert_eq!(p("noext"), Path::new("noext.recovered"));
    }
}
