# glide_pcl and OpenCV: the io tests write PCD variants glide never writes (ascii,
# binary_compressed, extra fields) and check the camera model against cv::projectPoints.
glide_add_test_suite(NAME io DEPS glide::io glide_pcl opencv_core opencv_imgcodecs opencv_calib3d)
