//! Dense linear algebra through faer (the only module that calls faer).
