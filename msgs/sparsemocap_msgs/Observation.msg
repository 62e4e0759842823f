# One observation for the decoders: the features of the current sensor window.

std_msgs/Header header      # stamp = sensor time of the end of the window
int32 cluster               # index of the nearest cluster centre (-1 if none)
float64[] cluster_scores    # per-cluster score (log-likelihood or negative distance), n_clusters
float64[] features          # projected (PCA/LDA) feature vector, dimensionless
string[] sites              # sensor sites that contributed, in feature order
float64[] limb_variation    # per site: RMS orientation change per frame over the recent frames, rad (eq. 24)
bool still                  # true when every site is below the stillness threshold
float64[] sensed_dheading   # gyro-sensed heading change into each frame of the window, rad (empty unless the model tracks heading from the gyros)
