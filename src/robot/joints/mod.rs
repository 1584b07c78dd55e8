//! Joint samples (head joints, IMU angles, touch sensors) from the team framework's shared
//! memory, one file per layout.
