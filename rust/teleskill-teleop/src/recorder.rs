pub struct Recorder;
