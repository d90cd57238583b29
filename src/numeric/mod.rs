//! Small numerical building blocks: complete elliptic integrals and a bracketing root
//! finder. Written here because each is a few dozen lines and the crates that offer them
//! either pull in far more or give curve fits rather than the exact functions.

pub mod elliptic;
pub mod roots;
