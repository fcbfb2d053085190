//! The report's tools, each running its kernels through a
//! [`Runner`](croquis_reference::kernel::Runner), so every tool runs on
//! every backend (the [`Engine`](crate::Engine) or a CPU runner).
//!
//! - posing with a line of action: [`bodyline`] (§2.2), [`loa`] (§2.3,
//!   §2.6), [`posing`] (§2.3–2.5), line after line by [`pose_steps`]
//!   with [`hold`] keeping pins and IK constraints (§2.4.2, §8);
//! - several characters and ghosts: [`select`] (§3, §6), [`ghost`] (posed
//!   by [`ghost_pose`]), posed
//!   together by [`scene_pose`] (§3.2.2–3.2.3);
//! - action surfaces: [`surface`], [`angle_length`] (§4), applied to a
//!   clip's bodyline by [`surface_pose`];
//! - trajectories: [`trajectory`] (§5), with [`chain`] and [`fabrik`]
//!   carrying an FK end's chain along (§5.5), and [`contact`] holding
//!   characters together while one is redrawn (§3.3), or posed
//!   ([`contact_pose`]).

pub mod angle_length;
pub mod bodyline;
pub mod chain;
pub mod contact;
pub mod contact_pose;
pub mod contact_spec;
pub mod fabrik;
pub mod fabrik_restart;
pub mod fabrik_search;
pub mod ghost;
pub mod ghost_pose;
pub mod hold;
pub mod limits;
pub mod loa;
pub mod pose_steps;
pub mod posing;
pub mod scene_pose;
pub mod select;
pub mod sketch_pose;
pub mod surface;
pub mod surface_pose;
pub mod trajectory;
