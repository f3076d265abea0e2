//! The pipeline's error type: every stage's error, with the sequence it happened in.

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    Io(#[from] mmuav_io::IoError),
    #[error("detection: {0}")]
    Detect(#[from] mmuav_detect::DetectError),
    #[error("models: {0}")]
    Learn(#[from] mmuav_learn::LearnError),
    #[error("tracking: {0}")]
    Track(#[from] mmuav_track::TrackError),
    #[error("smoothing: {0}")]
    Smooth(#[from] mmuav_smooth::SmoothError),
    #[error("sequence {sequence}: {source}")]
    InSequence {
        sequence: String,
        #[source]
        source: Box<PipelineError>,
    },
    #[error("{0}")]
    Data(String),
}

impl PipelineError {
    pub fn in_sequence(self, sequence: &str) -> Self {
        PipelineError::InSequence {
            sequence: sequence.to_string(),
            source: Box::new(self),
        }
    }
}
