//! `episodes`: the queries. Sorted by `scene_id, episode_key`. No goal information lives here.

crate::define_table! {
    /// One ObjectNav query: scene, category, start pose and optimal path length.
    pub struct EpisodeRow => "episodes", version 1, made_by "episodes", partitioned true,
    key [scene_id, episode_key],
    {
        /// Scene id.
        scene_id: String,
        /// `{scene}_{category}_{episode_id}`.
        episode_key: String,
        /// Episode id as in the dataset (repeats across categories).
        episode_id: String,
        /// Target category.
        category: String,
        /// Start x, metres (map frame).
        start_x_m: f64,
        /// Start y, metres.
        start_y_m: f64,
        /// Start z, metres.
        start_z_m: f64,
        /// Start heading, radians.
        start_yaw_rad: f64,
        /// ℓ: the episode's optimal geodesic length to the nearest goal viewpoint, metres.
        optimal_m: f64,
    }
}
