glide_add_test_suite(NAME apps DEPS glide::pipeline glide::cli_common
  REAL_DATA SlowEndToEnd.GlideRunWithoutFromOrToChoosesAReachableTargetOnTheScannedPart
            SlowEndToEnd.GlideRunWithoutFromOrToSucceedsOnTheStanfordBunnyStoodUpright
            SlowSeenTruth.ReportAgreesWithAnIndependentComputationOnTheScannedPart
            SlowMultiFrame.SixteenFramesOfTheScannedPart)
