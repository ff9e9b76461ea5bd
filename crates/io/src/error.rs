//! The errors of reading and writing piezoctl's files.
//!
//! Every variant names the file (or the flag, for outputs) and says where in it: the
//! line, the key, the column or the channel, what was expected and what was found. The
//! `Display` of a variant is the message a user reads; causes (an I/O error, the MCAP
//! library's error, a failed rendering) are its [`std::error::Error::source`], so that
//! a caller printing the chain (`anyhow`'s `{:#}` or a loop over `source()`) prints each
//! once.

use std::path::PathBuf;

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What a writer's `fill` closure may fail with: any error (the binary's `anyhow`
/// errors convert into it with `?`, as do I/O, CSV and this crate's errors).
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// A rate for a message: `50 kHz`, `12.5 kHz`, `800 Hz`, from a period in seconds.
fn rate_text(ts_s: f64) -> String {
    let f = 1.0 / ts_s;
    let trim = |x: f64| {
        let s = format!("{x:.6}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    };
    if f >= 1e3 {
        format!("{} kHz", trim(f / 1e3))
    } else {
        format!("{} Hz", trim(f))
    }
}

/// `", line N"` when the line is known.
fn at_line(line: &Option<usize>) -> String {
    line.map(|l| format!(", line {l}")).unwrap_or_default()
}

/// An error reading or writing a file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be opened or read.
    #[error("cannot read {}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },

    /// An input file of a named kind (`materials.toml`, ...) could not be read.
    #[error("cannot read {what} file {}", path.display())]
    ReadInput {
        /// What the file is, e.g. `materials.toml`.
        what: String,
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },

    /// A TOML file does not parse, or does not fit its schema (an unknown key, a
    /// value of the wrong type, a missing table).
    #[error("{file}{}: {message}", at_line(line))]
    Toml {
        /// The file's name (a path, or `<embedded ...>`).
        file: String,
        /// The line, when the TOML parser located the problem.
        line: Option<usize>,
        /// The parser's message.
        message: String,
    },

    /// A TOML file that parses but whose value at a key is unusable.
    #[error("{file}{}, key {key}: {message}", at_line(line))]
    Key {
        /// The file's name.
        file: String,
        /// The line of the key, when it is in the file.
        line: Option<usize>,
        /// `table.key` (or `key` at the top level, written `.key`).
        key: String,
        /// What was expected and what was found.
        message: String,
    },

    /// A model file's content is unusable as a whole (no single key is at fault).
    #[error("{file}: {message}")]
    Model {
        /// The file's name.
        file: String,
        /// What is wrong.
        message: String,
    },

    /// A HYBAS input file (materials or geometry) does not parse: where, with the key
    /// and the table in force when they are known.
    #[error(
        "{file} line {line}, column {column}{}: {message}",
        hybas_place(key, table)
    )]
    TomlAt {
        /// The file's name.
        file: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The key set on that line, if any.
        key: Option<String>,
        /// The table in force, e.g. `[[material]] #3`.
        table: Option<String>,
        /// The parser's message.
        message: String,
    },

    /// A HYBAS input file parses, but a value fails the physical checks.
    #[error("{file}{} (key `{key}`): {error}", line.map(|l| format!(" line {l}")).unwrap_or_default())]
    Hybas {
        /// The file's name.
        file: String,
        /// The line of the key, when it could be located.
        line: Option<usize>,
        /// The key at fault.
        key: String,
        /// The check that failed.
        error: Box<hybas::HybasError>,
    },

    /// A controller file whose `[discrete]` table was written for another rate than the
    /// loop's: its coefficients are not the law the loop would run.
    #[error(
        "{file}: its [discrete] table records the controller at {} (ts_s = {recorded_ts_s:?} s), \
         but the loop runs at {} ({flag}, {loop_ts_s:?} s): the recorded coefficients are not \
         what the loop would run; give {flag} {} or write the controller again at this rate \
         (piezoctl tune ... --rate {})",
        rate_text(*recorded_ts_s), rate_text(*loop_ts_s),
        rate_text(*recorded_ts_s).replace(' ', ""), rate_text(*loop_ts_s).replace(' ', "")
    )]
    RateMismatch {
        /// The controller file's name.
        file: String,
        /// The period its `[discrete]` table records (s).
        recorded_ts_s: f64,
        /// The loop's period (s).
        loop_ts_s: f64,
        /// The flag that set the loop's rate.
        flag: String,
    },

    /// A model or controller that control refuses (e.g. a controller law that cannot be
    /// discretised at the given rate).
    #[error("{what}")]
    Control {
        /// What was being built.
        what: String,
        /// Why.
        #[source]
        source: control::ControlError,
    },

    /// A record's sample period is unusable as a timebase.
    #[error("{}: sample period", path.display())]
    Timebase {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: plant::PlantError,
    },

    /// A record's paired samples are unusable for the estimators.
    #[error("{}", path.display())]
    Data {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: sysid::iddata::DataError,
    },

    /// A controller argument that is neither a file nor an embedded controller.
    #[error(
        "controller '{arg}' is neither a file nor one of the embedded controllers ({})",
        known.join(", ")
    )]
    UnknownController {
        /// The argument.
        arg: String,
        /// The embedded controllers' names.
        known: Vec<String>,
    },

    /// A CSV file whose content is unusable: a row, a column or the time stamps.
    #[error("{}{}: {message}", path.display(), row.map(|r| format!(", line {r}")).unwrap_or_default())]
    Csv {
        /// The file.
        path: PathBuf,
        /// The 1-based line of the file, when one row is at fault.
        row: Option<u64>,
        /// What is wrong, naming the column.
        message: String,
    },

    /// A CSV file that the CSV parser cannot read (the header line, a malformed row).
    #[error("{}: {what}", path.display())]
    CsvSyntax {
        /// The file.
        path: PathBuf,
        /// What was being read, e.g. `malformed line 12`.
        what: String,
        /// The parser's error.
        #[source]
        source: csv::Error,
    },

    /// A held signal longer than [`crate::csv_in::MAX_HELD_SAMPLES`].
    #[error("a held signal of {0}")]
    TooManySamples(String),

    /// A record of an unknown format.
    #[error("{}: unknown record format `.{ext}`: expected a .mcap, .csv (.txt, .tsv), .mat, .npy, .npz or .tdms file", path.display())]
    UnknownFormat {
        /// The file.
        path: PathBuf,
        /// Its extension.
        ext: String,
    },

    /// `--sample-rate` outside [`crate::record::SAMPLE_RATE_RANGE_HZ`].
    #[error(
        "{}: --sample-rate {rate_hz:e} Hz is outside the sample rates accepted, 1 mHz to \
         1 GHz ({:e} to {:e} Hz)",
        path.display(),
        crate::record::SAMPLE_RATE_RANGE_HZ.0,
        crate::record::SAMPLE_RATE_RANGE_HZ.1
    )]
    SampleRateRange {
        /// The record.
        path: PathBuf,
        /// The rate given.
        rate_hz: f64,
    },

    /// `--sample-rate` disagrees with the rate the file has.
    #[error(
        "{}: --sample-rate {flag_hz} Hz disagrees with the {what} ({file_hz} Hz): give the \
         file's rate or leave --sample-rate out",
        path.display()
    )]
    SampleRateDisagrees {
        /// The record.
        path: PathBuf,
        /// The rate given.
        flag_hz: f64,
        /// The file's rate.
        file_hz: f64,
        /// Where the file's rate comes from, e.g. `time stamps in column time_s`.
        what: String,
    },

    /// A channel holds a NaN or an infinity.
    #[error(
        "{}: channel {channel} has a non-finite sample ({value}) at index {index} (t = {t_s:.6} s)",
        path.display()
    )]
    NonFinite {
        /// The record.
        path: PathBuf,
        /// The channel.
        channel: String,
        /// The sample.
        value: f64,
        /// Its index.
        index: usize,
        /// Its time.
        t_s: f64,
    },

    /// A record has no numeric channel (named so, when `named`).
    #[error("{}: {}; the file has: {found}", path.display(), named.as_ref().map_or("no numeric channels found".to_string(), |n| format!("no numeric channel named {n}")))]
    NoNumericChannel {
        /// The record.
        path: PathBuf,
        /// The names asked for, `a or b`.
        named: Option<String>,
        /// The file's channels, read and not.
        found: String,
    },

    /// A channel named by a flag is missing, not read, or ambiguous.
    #[error("{}: {}; the file has: {found}", path.display(), problem.describe(name, flag))]
    Channel {
        /// The record.
        path: PathBuf,
        /// The name given.
        name: String,
        /// The flag it came from.
        flag: String,
        /// What is wrong with it.
        problem: ChannelProblem,
        /// The file's channels, read and not.
        found: String,
    },

    /// The input and output channels must be named.
    #[error(
        "{}: {}: {found}",
        path.display(),
        if *one_named {
            format!("name both --input-channel and --output-channel; the file has {count} channels")
        } else {
            format!("{count} channels, so name them with --input-channel and --output-channel")
        }
    )]
    NameChannels {
        /// The record.
        path: PathBuf,
        /// One of the two was named (and the rest is not one channel).
        one_named: bool,
        /// Channels in the file.
        count: usize,
        /// The file's channels.
        found: String,
    },

    /// `--input-channel` and `--output-channel` name the same channel.
    #[error("{}: --input-channel and --output-channel name the same channel {channel}", path.display())]
    SameChannel {
        /// The record.
        path: PathBuf,
        /// The channel.
        channel: String,
    },

    /// The input and output channels have different sample rates.
    #[error(
        "{}: channels {} and {} have different sample rates ({} Hz and {} Hz): resample one first",
        path.display(), channels.0, channels.1, rates_hz.0, rates_hz.1
    )]
    RatesDiffer {
        /// The record.
        path: PathBuf,
        /// Input and output.
        channels: (String, String),
        /// Their rates.
        rates_hz: (f64, f64),
    },

    /// A channel's stamps are too far from a uniform grid.
    #[error("{}: channel {channel}: {message}", path.display())]
    Stamps {
        /// The record.
        path: PathBuf,
        /// The channel.
        channel: String,
        /// Which sample, how far, from which grid.
        message: String,
    },

    /// The input and output channels start a fraction of a sample apart.
    #[error(
        "{}: channels {} and {} start {offset_samples:.3} samples apart, not a whole number: their clocks are not aligned",
        path.display(), channels.0, channels.1
    )]
    NotAligned {
        /// The record.
        path: PathBuf,
        /// Input and output.
        channels: (String, String),
        /// The output's start after the input's, in samples.
        offset_samples: f64,
    },

    /// A MAT-file, NumPy or TDMS record whose content is unusable: where (the variable,
    /// array, member or channel) and what is wrong.
    #[error("{}{}: {message}", path.display(), place.as_ref().map(|p| format!(", {p}")).unwrap_or_default())]
    LabFile {
        /// The file.
        path: PathBuf,
        /// Where in it, e.g. `variable rec.voltage` or `channel 'g'/'u'`.
        place: Option<String>,
        /// What is wrong.
        message: String,
    },

    /// An MCAP file that is not one, or whose structure is damaged.
    #[error("{}: {message}", path.display())]
    Mcap {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },

    /// An MCAP record the MCAP library could not read.
    #[error("{}: corrupt or truncated MCAP file", path.display())]
    McapCorrupt {
        /// The file.
        path: PathBuf,
        /// The library's error.
        #[source]
        source: mcap::McapError,
    },

    /// A channel of an MCAP file whose messages cannot be decoded.
    #[error("{}: channel {channel}", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// The channel's topic.
        channel: String,
        /// Which message and what is wrong with it.
        #[source]
        source: DecodeError,
    },

    /// The MCAP writer failed (in memory).
    #[error("{what}")]
    McapWrite {
        /// The step, e.g. `cannot finish the MCAP file`.
        what: &'static str,
        /// The library's error.
        #[source]
        source: mcap::McapError,
    },

    /// An output whose extension names no format the command writes.
    #[error("{output}: unknown extension '{ext}', expected {expected}")]
    OutputExtension {
        /// The flag and the file, e.g. `--plot out.txt`.
        output: String,
        /// The extension found.
        ext: String,
        /// Those accepted, e.g. `.svg or .png`.
        expected: String,
    },

    /// An output that is one of the command's inputs.
    #[error("{output} is also an input of this command: refusing to overwrite it")]
    OutputIsInput {
        /// The output, e.g. `output file r.csv` or `-o r.csv`.
        output: String,
    },

    /// An output whose directory does not exist.
    #[error("cannot write {output}: directory {} does not exist", dir.display())]
    NoDirectory {
        /// The output.
        output: String,
        /// Its directory.
        dir: PathBuf,
    },

    /// An output whose directory refuses a new file.
    #[error("{what}: directory {} is not writable", dir.display())]
    NotWritable {
        /// The output, e.g. `cannot write out.csv` or `-o out.toml`.
        what: String,
        /// Its directory.
        dir: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },

    /// Rendering an output failed; nothing was written.
    #[error("while writing {}", path.display())]
    Write {
        /// The output.
        path: PathBuf,
        /// What failed.
        #[source]
        source: BoxError,
    },

    /// The finished output could not be moved into place.
    #[error("cannot write {}", path.display())]
    Persist {
        /// The output.
        path: PathBuf,
        /// Why.
        #[source]
        source: tempfile::PersistError,
    },

    /// A finished output of a batch could not be moved into place.
    #[error("cannot write {}", path.display())]
    PersistPath {
        /// The output.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },

    /// An output that names an existing directory.
    #[error("{output} is a directory: name a file to write")]
    OutputIsDirectory {
        /// The output, e.g. `-o out` or `output file out`.
        output: String,
    },

    /// Nothing to write: the identification chose no model.
    #[error("no model to write")]
    NoModel,

    /// Serialising a file failed.
    #[error("cannot serialise {what}: {message}")]
    Serialize {
        /// What was being written.
        what: &'static str,
        /// The serialiser's message.
        message: String,
    },

    /// Writing to an output stream failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// What is wrong with a channel a flag names.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum ChannelProblem {
    /// No channel has that name.
    Missing,
    /// The file has it, but it was not read: why (not numeric, empty, not asked for).
    NotRead(String),
    /// More than one channel has that name (with and without a leading `/`).
    Ambiguous,
}

impl ChannelProblem {
    fn describe(&self, name: &str, flag: &str) -> String {
        match self {
            ChannelProblem::Missing => format!("no channel `{name}` (from {flag})"),
            ChannelProblem::NotRead(why) => format!("channel `{name}` (from {flag}) is {why}"),
            ChannelProblem::Ambiguous => format!("channel `{name}` (from {flag}) is ambiguous"),
        }
    }
}

fn hybas_place(key: &Option<String>, table: &Option<String>) -> String {
    match (key, table) {
        (Some(k), Some(t)) => format!(" (key `{k}` in {t})"),
        (Some(k), None) => format!(" (key `{k}`)"),
        (None, Some(t)) => format!(" (in {t})"),
        (None, None) => String::new(),
    }
}

mod decode;
#[cfg(test)]
mod tests;

pub use decode::DecodeError;
