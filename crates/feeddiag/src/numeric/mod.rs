//! Small numerical building blocks: complete elliptic integrals, a bracketing root
//! finder, and the incomplete gamma function (χ² tails). Written here because each is a few dozen lines and the crates that offer them
//! either pull in far more or give curve fits rather than the exact functions.

pub mod elliptic;
pub mod gamma;
pub mod roots;
